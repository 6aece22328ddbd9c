"""Physics parity with MPE: the core reproduces mpe2 simple_spread trajectories (v3 or v4)."""

import numpy as np
import pytest

from ugvbench.env import CommNavCore, scenario_config
from ugvbench.env.mpe2_compat import simple_spread


def _spread_like_core() -> CommNavCore:
    """The core with radio, obstacles and boundary terms off and simple_spread's entities."""
    cfg = scenario_config(
        "main",
        n_ugvs=3,
        n_bs=0,
        bs_start=(),
        n_targets=3,
        n_obstacles=0,
        radio=False,
        w_bound=0.0,
        w_comm=0.0,
        ugv_radius=0.15,
        spawn_half=1.0,
    )
    return CommNavCore(cfg, num_envs=1)


def _mpe_action(u: np.ndarray) -> np.ndarray:
    """mpe2's continuous 5-vector whose force is ``u``: u_x = a2 - a1, u_y = a4 - a3."""
    a = np.zeros(5, dtype=np.float32)
    a[1], a[2] = np.maximum(-u[0], 0), np.maximum(u[0], 0)
    a[3], a[4] = np.maximum(-u[1], 0), np.maximum(u[1], 0)
    return a


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("overlap", [False, True])
def test_trajectories_match_mpe2(seed: int, overlap: bool):
    env = simple_spread().parallel_env(N=3, local_ratio=0.0, continuous_actions=True, max_cycles=25)
    env.reset(seed=seed)
    world = env.unwrapped.world
    if overlap:  # force contacts: agents 0 and 1 overlap, agent 2 touches agent 1
        world.agents[0].state.p_pos = np.array([0.10, 0.00])
        world.agents[1].state.p_pos = np.array([0.20, 0.05])
        world.agents[2].state.p_pos = np.array([0.40, 0.02])
    pos = np.stack([a.state.p_pos for a in world.agents])[None].copy()
    targets = np.stack([lm.state.p_pos for lm in world.landmarks])[None].copy()
    core = _spread_like_core()
    core.set_state(pos, targets=targets)

    rng = np.random.default_rng(seed)
    contacts = 0
    for _ in range(25):
        u = rng.uniform(-1, 1, size=(3, 2)).astype(np.float32).astype(np.float64)
        obs_m, rew_m, *_ = env.step({f"agent_{i}": _mpe_action(u[i]) for i in range(3)})
        obs_c, _, _, info = core.step(u[None])
        contacts += int(info.collisions[0])
        for i, agent in enumerate(world.agents):
            np.testing.assert_allclose(core.pos[0, i], agent.state.p_pos, rtol=0, atol=1e-10)
            np.testing.assert_allclose(core.vel[0, i], agent.state.p_vel, rtol=0, atol=1e-10)
            # observation: mpe2's [vel, pos, landmarks, others, comm] vs ours without SIR
            ours = np.delete(obs_c[i][0], 4)
            np.testing.assert_allclose(ours, obs_m[f"agent_{i}"][: ours.size], atol=1e-5)
        # the distance term is simple_spread's global reward
        assert info.distance[0] == pytest.approx(-rew_m["agent_0"], abs=1e-9)
    if overlap:
        assert contacts > 0  # the contact forces really acted


def test_immovable_entities_do_not_move_and_push_back():
    cfg = scenario_config("main", n_ugvs=1, n_targets=1, n_obstacles=1, radio=False)
    core = CommNavCore(cfg, num_envs=1)
    pos = np.array([[[0.0, 0.0], [0.5, 0.5], [0.12, 0.0]]])  # UGV overlaps the obstacle
    core.set_state(pos, targets=np.zeros((1, 1, 2)))
    for _ in range(5):
        core.step(np.zeros((1, 2, 2)))
    np.testing.assert_array_equal(core.pos[0, 2], [0.12, 0.0])
    assert core.pos[0, 0, 0] < 0.0  # pushed away in -x


@pytest.mark.parametrize("mobile_bs", [True, False])
def test_contact_forces_and_collisions_equal_the_pairwise_loop(mobile_bs: bool):
    """The grid evaluation (near pairs only, summed per vehicle row) against mpe2's pair loop."""
    cfg = scenario_config("main", mobile_bs=mobile_bs, radio=False)
    b = 6
    core = CommNavCore(cfg, num_envs=b)
    rng = np.random.default_rng(3)
    pos = rng.uniform(-0.3, 0.3, (b, core.n_entities, 2))  # crowded: many contacts
    core.set_state(pos, targets=np.zeros((b, cfg.n_targets, 2)))
    radii = core.physics.radii[cfg.n_targets :]
    v, e = core.n_vehicles, core.n_entities
    movable = np.r_[core.physics.movable, np.zeros(e - v, dtype=bool)]
    force = np.zeros((b, v, 2))
    contacts = np.zeros(b, dtype=np.int64)
    k = cfg.contact_margin
    for w in range(b):
        for i in range(v):
            for j in range(i + 1, e):
                delta = pos[w, i] - pos[w, j]
                dist = np.sqrt(np.sum(delta**2))
                contacts[w] += dist < radii[i] + radii[j]
                pen = np.logaddexp(0, -(dist - radii[i] - radii[j]) / k) * k
                f = cfg.contact_force * delta / dist * pen
                if movable[i]:
                    force[w, i] += f
                if j < v and movable[j]:
                    force[w, j] -= f
    assert contacts.sum() > b  # the state really is crowded
    got = core.physics.contact_forces(core._rel, core._dist)
    np.testing.assert_allclose(got, force, rtol=1e-12, atol=1e-15)
    _, _, _, info = core.step(np.zeros((b, core.n_agents, 2)))
    np.testing.assert_array_equal(info.collisions, contacts)
