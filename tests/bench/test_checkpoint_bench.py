"""The checkpoint benchmark measures what a run's checkpoints cost, side by side."""

from ugvbench.bench.checkpoint_bench import run_checkpoint_bench


def test_a_checkpoint_costs_the_replay_in_use_and_little_more():
    (r,) = run_checkpoint_bench(["maddpg"], every=1000, batches=1, episodes=2500)
    assert len(r.checkpoint_s) == len(r.sizes) == 2  # at 1,000 and 2,000 episodes
    replay_row = (2 * 104 + 4 * 2 + 4 + 1) * 4  # obs, next obs, actions, rewards, done
    assert r.sizes[1] > 2000 * 25 * replay_row  # the replay's 50,000 rows in use, not 1e6
    assert r.bound[0] < r.sizes[0] < 1.5 * r.bound[0] + 5e6  # + optimiser state and tables
    assert r.overhead > 0 and r.run_s > 0
