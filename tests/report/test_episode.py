"""One evaluation episode of a stored policy, drawn step by step and written as a GIF."""

import numpy as np
from PIL import Image
from typer.testing import CliRunner

import ugvbench
from ugvbench.cli import app
from ugvbench.experiment.run_files import write_run_dir
from ugvbench.experiment.runner import RunConfig, run
from ugvbench.report.episode import episode_frames


def _run_dir(tmp_path):
    cfg = RunConfig(algorithm="scripted", episodes=4, num_envs=4, eval_every=4, eval_episodes=4)
    write_run_dir(run(cfg), tmp_path / "run")
    return tmp_path / "run"


def test_the_episode_is_the_runs_evaluation_episode_drawn_at_every_step(tmp_path):
    policy = ugvbench.load_policy(_run_dir(tmp_path))
    drawn = episode_frames(policy, episode=2, size=240)
    assert len(drawn.frames) == 26  # the start and each of the 25 steps
    assert drawn.ret == policy.final_evaluation["return"].iloc[2]  # evaluation seed 2
    first, last = drawn.frames[0], drawn.frames[-1]
    assert first.shape == (240, 240, 3) and first.dtype == np.uint8
    assert (first != last).mean() > 0.01  # the vehicles moved and left trails


def test_render_episode_writes_a_gif_and_refuses_other_formats(tmp_path):
    folder = _run_dir(tmp_path)
    gif = tmp_path / "episode.gif"
    res = CliRunner().invoke(app, ["render", "episode", str(folder), "--out", str(gif)])
    assert res.exit_code == 0, res.output
    said = " ".join(res.output.split())
    assert "26 frames of scripted main seed 0 on main, evaluation seed 0: return" in said
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.n_frames >= 20
    res = CliRunner().invoke(app, ["render", "episode", str(folder), "--out", "e.webm"])
    assert res.exit_code == 2 and "write a .gif or .mp4 file" in res.output
