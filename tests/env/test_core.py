"""The batched core: equals independent environments; reward and metrics on hand-built states."""

import numpy as np
import pytest

from ugvbench.env import CommNavCore, EpisodeAccumulator, scenario_config
from ugvbench.env.radio import sir_db


def _run(core: CommNavCore, actions: np.ndarray, seed):
    """Two episodes (the second continues the random streams); everything they produce."""
    out = []
    obs = core.reset(seed=seed)
    for episode in range(2):
        if episode:
            obs = core.reset()
        out.append(np.concatenate(obs, axis=-1))
        for t in range(core.config.max_steps):
            obs, reward, truncated, info = core.step(actions[episode, t])
            out += [
                np.concatenate(obs, axis=-1),
                reward[:, None],
                info.sir_db,
                info.collisions[:, None],
            ]
        assert truncated
    return out


@pytest.mark.parametrize("scenario", ["main", "generalisation-1"])
def test_batch_equals_independent_environments(scenario):
    cfg = scenario_config(scenario)
    b = 4
    rng = np.random.default_rng(0)
    n_agents = cfg.n_ugvs + cfg.n_bs
    actions = rng.uniform(-1, 1, size=(2, cfg.max_steps, b, n_agents, 2))
    children = np.random.SeedSequence(7).spawn(b)
    batched = _run(CommNavCore(cfg, num_envs=b), actions, seed=7)
    for i in range(b):
        single = _run(CommNavCore(cfg, num_envs=1), actions[:, :, i : i + 1], seed=[children[i]])
        for got, want in zip(batched, single, strict=True):
            np.testing.assert_array_equal(got[i : i + 1], want)


def test_explicit_seed_per_environment_and_repeatability():
    cfg = scenario_config("main")
    a = CommNavCore(cfg, num_envs=3)
    obs_a = np.concatenate(a.reset(seed=[1, 2, 3]), axis=-1)
    single = np.concatenate(CommNavCore(cfg, num_envs=1).reset(seed=[2]), axis=-1)
    np.testing.assert_array_equal(obs_a[1:2], single)
    obs_b = np.concatenate(CommNavCore(cfg, num_envs=3).reset(seed=[1, 2, 3]), axis=-1)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert not np.array_equal(obs_a[0], obs_a[1])
    with pytest.raises(ValueError, match="seed: got 2 seeds for 3 environments"):
        a.reset(seed=[1, 2])


def test_observation_sizes_follow_the_spec():
    core = CommNavCore(scenario_config("main"), num_envs=2)
    obs = core.reset(seed=0)
    assert [o.shape for o in obs] == [(2, 27)] * 3 + [(2, 23)]
    assert all(o.dtype == np.float32 for o in obs)
    assert core.agents == ["ugv_0", "ugv_1", "ugv_2", "bs_0"]
    g1 = CommNavCore(scenario_config("generalisation-1"), num_envs=1)
    assert g1.obs_dims == [5 + 8 + 8 + 14] * 4 + [4 + 12 + 14]


def test_observation_contents():
    cfg = scenario_config("main", fading="none")
    core = CommNavCore(cfg, num_envs=1)
    pos = np.array([[[0.1, 0.2], [0.5, 0.5], [-0.5, 0.4], [0.0, 0.0]] + [[0.7, -0.7]] * 5])
    targets = np.array([[[0.3, 0.3], [-0.3, 0.6], [0.0, -0.8]]])
    obs = core.set_state(pos, targets=targets)
    u0 = obs[0][0]
    np.testing.assert_allclose(u0[2:4], [0.1, 0.2])
    np.testing.assert_allclose(u0[4], sir_db(pos[0, :3], mobile_bs=(0.0, 0.0))[0] / 10, rtol=1e-5)
    np.testing.assert_allclose(u0[5:7], [0.2, 0.1], atol=1e-7)  # target 0 relative to UGV 0
    np.testing.assert_allclose(u0[11:13], [0.4, 0.3], atol=1e-7)  # UGV 1 relative to UGV 0
    np.testing.assert_allclose(u0[15:17], [-0.1, -0.2], atol=1e-7)  # the mobile BS
    np.testing.assert_allclose(u0[17:19], [0.6, -0.9], atol=1e-7)  # obstacle 0
    bs = obs[3][0]
    np.testing.assert_allclose(bs[4:6], [0.1, 0.2], atol=1e-7)  # UGV 0 relative to the BS
    np.testing.assert_allclose(bs[10:13], core.sir[0] / 10, rtol=1e-6)


def _hand_built(fading: str = "none", version: int = 2):
    cfg = scenario_config("main", fading=fading, reward_version=version)
    core = CommNavCore(cfg, num_envs=1)
    ugvs = [[0.0, 0.5], [0.05, 0.5], [0.95, -0.2]]  # 0 and 1 touch; 2 is in the boundary band
    obstacles = [[-0.5, -0.5], [-0.42, -0.5], [0.6, 0.6], [-0.8, 0.8], [0.3, -0.6]]  # 0, 1 touch
    pos = np.array([[*ugvs, [0.0, 0.0], *obstacles]])
    targets = np.array([[[0.0, 0.0], [0.05, 0.8], [0.95, -0.2]]])
    core.set_state(pos, targets=targets)
    return core, pos, targets


def test_reward_terms_on_a_hand_built_state():
    core, pos, _targets = _hand_built(version=1)
    # zero velocity: positions do not change during the first step, so terms are known
    _, reward, truncated, info = core.step(np.zeros((1, 4, 2)))
    np.testing.assert_allclose(core.pos, pos)
    sir = sir_db(pos[0, :3], mobile_bs=(0.0, 0.0))
    comm = np.clip(sir, -10, 20).sum() / 10  # version 1: the clipped SIR, all weights 1
    distance = 0.5 + 0.3 + 0.0  # nearest UGV to each target
    collisions = 1  # UGV 0 - UGV 1; the touching obstacles do not count
    boundary = 10 * (0.95 - 0.9)
    assert info.comm[0] == pytest.approx(comm)
    assert info.distance[0] == pytest.approx(distance)
    assert info.collisions[0] == collisions
    assert info.boundary[0] == pytest.approx(boundary)
    assert info.outside[0] == 0 and info.covered[0] == 1
    assert reward[0] == pytest.approx(comm - distance - collisions - boundary)
    assert not truncated


def test_reward_version_2_on_a_hand_built_state():
    """Version 2 (SPEC 5): 0.5 x the SIR's shortfall below 10 dB (clipped at 0 dB) per UGV,
    the distance and collisions as in version 1, and the boundary term over the BS too."""
    core, pos, _ = _hand_built(version=2)
    sir = sir_db(pos[0, :3], mobile_bs=(0.0, 0.0))
    _, reward, _, info = core.step(np.zeros((1, 4, 2)))
    comm = 0.5 * (np.clip(sir, 0, 10) - 10).sum() / 10
    assert info.comm[0] == pytest.approx(comm) and info.comm[0] <= 0
    assert reward[0] == pytest.approx(comm - (0.5 + 0.3) - 1 - 10 * (0.95 - 0.9))
    # a UGV with better SIR is never worse off; one at 10 dB or more loses nothing
    cfg = core.config
    q = cfg.comm_quality(np.array([-20.0, 0.0, 5.0, 10.0, 25.0]))
    np.testing.assert_allclose(q, [-0.5, -0.5, -0.25, 0.0, 0.0])
    # the mobile BS in the boundary band, then outside: penalised and counted apart
    for bs, bound, out in (((0.95, 0.0), 0.5, 0), ((1.2, 0.0), np.exp(0.4), 1)):
        moved = pos.copy()
        moved[0, 3] = bs
        core.set_state(moved, targets=_)
        _, _, _, info = core.step(np.zeros((1, 4, 2)))
        assert info.boundary[0] == pytest.approx(10 * (0.95 - 0.9) + bound)
        assert info.bs_outside[0] == out and info.outside[0] == 0
    v1, _, _ = _hand_built(version=1)
    v1.set_state(moved, targets=_)
    _, _, _, info = v1.step(np.zeros((1, 4, 2)))
    assert info.boundary[0] == pytest.approx(10 * (0.95 - 0.9)) and info.bs_outside[0] == 1


def test_boundary_penalty_is_simple_tags():
    core, _, _ = _hand_built()
    x = np.array([0.0, 0.89, 0.95, 1.0, 1.2, 3.0])
    np.testing.assert_allclose(
        core.boundary_penalty(x), [0, 0, 0.5, 1.0, np.exp(0.4), 10.0], rtol=1e-12
    )


def test_collisions_with_obstacles_and_outside_count():
    cfg = scenario_config("main", fading="none")
    core = CommNavCore(cfg, num_envs=1)
    pos = np.array(
        [[[0.0, 0.5], [1.1, 0.0], [-0.5, -0.45]] + [[0.0, 0.0]] + [[-0.5, -0.5]] + [[0.6, 0.6]] * 4]
    )
    core.set_state(pos, targets=np.zeros((1, 3, 2)))
    _, _reward, _, info = core.step(np.zeros((1, 4, 2)))
    assert info.outside[0] == 1
    assert info.boundary[0] == pytest.approx(np.exp(0.2))
    # UGV 2 - obstacle 0 only: the four stacked obstacles touch each other but involve no vehicle
    assert info.collisions[0] == 1


def test_episode_metrics():
    core, _, _ = _hand_built()
    acc = EpisodeAccumulator(1, outage_db=0.0)
    rewards, infos = [], []
    for _ in range(3):
        _, r, _, info = core.step(np.zeros((1, 4, 2)))
        acc.add(r, info)
        rewards.append(r[0])
        infos.append(info)
    m = acc.result()
    assert m["return"][0] == pytest.approx(sum(rewards))
    assert m["comm_return"][0] == pytest.approx(sum(i.comm[0] for i in infos))
    sirs = np.concatenate([i.sir_db[0] for i in infos])
    assert m["mean_sir_db"][0] == pytest.approx(sirs.mean())
    assert m["outage_rate"][0] == pytest.approx((sirs < 0).mean())
    assert m["collisions"][0] == sum(int(i.collisions[0]) for i in infos)
    assert m["final_distance"][0] == pytest.approx(infos[-1].distance[0])
    assert m["targets_covered"][0] == infos[-1].covered[0]


def test_discrete_actions_are_mpe_moves():
    cfg = scenario_config("main", continuous_actions=False)
    core = CommNavCore(cfg, num_envs=1)
    core.reset(seed=0)
    core.vel[:] = 0.0
    core.step(np.array([[2, 4, 1, 0]]))  # +x, +y, -x, no-op
    v = core.vel[0, :4]
    assert v[0, 0] > 0.4 and v[1, 1] > 0.4 and v[2, 0] < -0.4
    with pytest.raises(ValueError, match="actions: expected shape"):
        core.step(np.zeros((1, 4, 2)))


def test_fixed_bs_never_moves_and_mobile_bs_does():
    for mobile in (True, False):
        core = CommNavCore(scenario_config("main", mobile_bs=mobile), num_envs=2)
        core.reset(seed=0)
        for _ in range(10):
            core.step(np.ones((2, 4, 2)))
        moved = np.abs(core.pos[:, 3] - 0.0).max()
        assert (moved > 0.1) if mobile else (moved == 0.0)


def test_radio_off_gives_zero_sir_and_fading_none_is_deterministic():
    core = CommNavCore(scenario_config("main", radio=False), num_envs=1)
    core.reset(seed=0)
    _, _, _, info = core.step(np.zeros((1, 4, 2)))
    assert np.all(info.sir_db == 0.0) and info.comm[0] == 0.0
    a = CommNavCore(scenario_config("main", fading="none"), num_envs=1)
    a.reset(seed=0)
    sir = sir_db(a.pos[0, :3], mobile_bs=a.pos[0, 3])
    np.testing.assert_allclose(a.sir[0], sir)


def test_step_protocol():
    core = CommNavCore(scenario_config("main"), num_envs=1)
    with pytest.raises(RuntimeError, match="before reset"):
        core.step(np.zeros((1, 4, 2)))
    core.reset(seed=0)
    for _ in range(25):
        *_, truncated, _ = core.step(np.zeros((1, 4, 2)))
    assert truncated
    with pytest.raises(RuntimeError):
        core.step(np.zeros((1, 4, 2)))
    with pytest.raises(ValueError, match="num_envs"):
        CommNavCore(scenario_config("main"), num_envs=0)


def _random_state(core: CommNavCore, seed: int) -> None:
    """A random state with contacts and UGVs past the boundary band, and random fading."""
    rng = np.random.default_rng(seed)
    c, b = core.config, core.num_envs
    pos = rng.uniform(-1.1, 1.1, (b, core.n_entities, 2))
    vel = rng.uniform(-0.5, 0.5, (b, core.n_entities, 2))
    fading = rng.exponential(1.0, (b, c.max_steps + 1, c.n_ugvs, c.n_cells))
    core.set_state(pos, vel, rng.uniform(-0.9, 0.9, (b, c.n_targets, 2)), fading)


@pytest.mark.parametrize(
    ("scenario", "version"), [("main", 2), ("generalisation-1", 2), ("main", 1)]
)
def test_step_equals_the_spec_written_out(scenario, version):
    """Observations (one gather), SIR (max, gather, contraction) and the reward terms (one
    segmented sum) against SPEC 4-5 and eq. 1 written out per environment, in both reward
    versions: the boundary term over the UGVs (1) or every vehicle (2), the comm term the
    clipped SIR (1) or its shortfall below the high clip (2)."""
    cfg = scenario_config(scenario, reward_version=version)
    core = CommNavCore(cfg, num_envs=16)
    _random_state(core, 1)
    fading = core._fading.copy()
    actions = np.random.default_rng(2).uniform(-1, 1, (16, core.n_agents, 2))
    obs, reward, _, info = core.step(actions)
    m, v, t = cfg.n_ugvs, cfg.n_vehicles, 1
    radio = core.radio
    for w in range(16):
        pos, vel, tg = core.pos[w], core.vel[w], core.targets[w]
        mean = radio.mean_power_mw(pos[:m], radio.site_positions(pos[m:v]))
        sir = []
        for u in range(m):
            s = int(np.argmax(mean[u]))
            p = mean[u] * fading[w, t, u]
            sir.append(10 * np.log10(p[s] / (p.sum() - p[s])))
        np.testing.assert_allclose(info.sir_db[w], sir, rtol=1e-12, atol=1e-12)
        q = np.clip(info.sir_db[w], cfg.sir_clip_low_db, cfg.sir_clip_high_db)
        q = cfg.w_comm * (q - (cfg.sir_clip_high_db if version == 2 else 0)) / cfg.sir_scale_db
        d = np.linalg.norm(tg[:, None] - pos[None, :m], axis=-1).min(axis=1)
        pairs = [(i, j) for i in range(v) for j in range(i + 1, core.n_entities)]
        radii = core.physics.radii[cfg.n_targets :]
        n_coll = sum(np.linalg.norm(pos[i] - pos[j]) < radii[i] + radii[j] for i, j in pairs)
        x = np.abs(pos[: v if version == 2 else m]).ravel()
        bound = core.boundary_penalty(x).sum()
        assert info.comm[w] == pytest.approx(q.sum(), rel=1e-12)
        assert info.distance[w] == pytest.approx(d.sum(), rel=1e-12)
        assert info.covered[w] == (d < cfg.cover_radius).sum()
        assert info.collisions[w] == n_coll
        assert info.boundary[w] == pytest.approx(bound, rel=1e-12)
        assert info.outside[w] == (np.abs(pos[:m]) > cfg.arena_half).any(axis=-1).sum()
        assert info.bs_outside[w] == (np.abs(pos[m:v]) > cfg.arena_half).any(axis=-1).sum()
        want = q.sum() - cfg.w_dist * d.sum() - cfg.w_coll * n_coll - cfg.w_bound * bound
        assert reward[w] == pytest.approx(want, rel=1e-12)
        for u in range(m):  # SPEC 4: own velocity, position, SIR / 10, then the others
            others = np.delete(np.concatenate([tg, pos]), cfg.n_targets + u, axis=0) - pos[u]
            want = np.concatenate([vel[u], pos[u], [info.sir_db[w, u] / 10], others.ravel()])
            np.testing.assert_array_equal(obs[u][w], want.astype(np.float32))
        for i in range(m, v):
            rel = pos - pos[i]
            want = np.concatenate(
                [vel[i], pos[i], rel[:m].ravel(), info.sir_db[w] / 10, rel[v:].ravel()]
            )
            np.testing.assert_array_equal(obs[i][w], want.astype(np.float32))
    assert (info.outside > 0).any() and (info.collisions > 0).any()  # both branches ran


def test_large_batch_equals_independent_environments():
    cfg = scenario_config("main")
    b = 33
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(2, cfg.max_steps, b, 4, 2))
    children = np.random.SeedSequence(11).spawn(b)
    batched = _run(CommNavCore(cfg, num_envs=b), actions, seed=11)
    for i in (0, 20, 32):
        single = _run(CommNavCore(cfg, num_envs=1), actions[:, :, i : i + 1], seed=[children[i]])
        for got, want in zip(batched, single, strict=True):
            np.testing.assert_array_equal(got[i : i + 1], want)


def test_accumulator_equals_plain_sums():
    core = CommNavCore(scenario_config("main"), num_envs=5)
    core.reset(seed=3)
    acc = EpisodeAccumulator(5, outage_db=2.0)
    rng = np.random.default_rng(4)
    steps = []
    for _ in range(25):
        _, r, _, info = core.step(rng.uniform(-1, 1, (5, 4, 2)))
        acc.add(r, info)
        steps.append((r, info))
    m = acc.result()
    np.testing.assert_array_equal(m["return"], np.sum([r for r, _ in steps], axis=0))
    np.testing.assert_array_equal(m["collisions"], np.sum([i.collisions for _, i in steps], 0))
    sir = np.stack([i.sir_db for _, i in steps])  # (T, B, M)
    np.testing.assert_allclose(m["mean_sir_db"], sir.mean(axis=(0, 2)), rtol=1e-13)
    np.testing.assert_array_equal(m["outage_rate"], (sir < 2.0).mean(axis=(0, 2)))
    assert core.obs_dims == [core.ugv_obs_dim] * 3 + [core.bs_obs_dim]
