"""An evaluation episode of a stored policy, drawn frame by frame and written as a GIF (or
MP4 where ffmpeg is installed): ``ugvbench render episode``.

The episode is the policy's deterministic evaluation episode on evaluation seed ``episode``
(:func:`ugvbench.experiment.runner.play`; seed 0 is the first episode of the run's own
evaluations and of Fig. 8), one frame per step from the start, drawn by the environment's
:class:`~ugvbench.env.render.FrameDrawer`: each UGV in its own colour with its trail and its
SIR, the mobile BS over the mean-SIR map it makes, targets and obstacles.
"""

from __future__ import annotations

import io
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ugvbench.env.render import FrameDrawer
from ugvbench.experiment.policy import LoadedPolicy, PolicyError
from ugvbench.experiment.run_files import atomic_write_bytes
from ugvbench.experiment.runner import play
from ugvbench.report.arena import entity_paths

__all__ = ["EPISODE_FORMATS", "Episode", "episode_frames", "write_episode"]

#: What ``render episode --out`` may end with.
EPISODE_FORMATS = (".gif", ".mp4")


@dataclass
class Episode:
    """The frames of one episode, and what they show."""

    frames: list[np.ndarray]
    ret: float
    targets_covered: float
    scenario: str


def episode_frames(
    policy: LoadedPolicy,
    episode: int = 0,
    scenario: str | None = None,
    env: dict[str, Any] | None = None,
    size: int = 420,
) -> Episode:
    """Play evaluation episode ``episode`` with ``policy`` and draw every step."""
    learner, run_env = policy.learner(scenario, env)
    config = getattr(run_env, "env_config", None)
    if config is None:
        raise PolicyError(f"{scenario or policy.run_config.scenario}: only CommNav is drawn")
    metrics, frames = play(learner, run_env, 1, first_seed=episode, keep_paths=1)
    paths = pd.concat(frames, ignore_index=True)
    static = paths[paths.step == 0]
    targets = static[static.entity == "target"][["x", "y"]].to_numpy()
    obstacles = static[static.entity == "obstacle"][["x", "y"]].to_numpy()
    xy = entity_paths(paths, "ugv")  # (M, T + 1, 2)
    sir = entity_paths(paths, "ugv", ("sir_db",))[..., 0]
    n, steps = xy.shape[0], xy.shape[1] - 1
    bs_xy = entity_paths(paths, "bs")
    if not len(bs_xy):
        bs_xy = np.zeros((0, steps + 1, 2))
    drawer = FrameDrawer(config, size=size)
    ret = float(metrics["return"][0])
    name = scenario or policy.run_config.scenario
    images = [
        drawer.draw(
            xy[:, t],
            bs_xy[:, t],
            targets,
            obstacles,
            sir[:, t],
            trails=[xy[i, : t + 1] for i in range(n)],
            title=f"{policy.label} on {name}, evaluation seed {episode}: step {t}/{steps}",
        )
        for t in range(steps + 1)
    ]
    covered = float(metrics["targets_covered"][0]) if "targets_covered" in metrics else np.nan
    return Episode(images, ret, covered, name)


def write_episode(episode: Episode, out: Path, fps: float = 6.0) -> Path:
    """Write the frames as ``out`` (.gif with Pillow; .mp4 with ffmpeg), atomically; the last
    frame is held for a second."""
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in EPISODE_FORMATS:
        raise ValueError(f"--out {out}: write a {' or '.join(EPISODE_FORMATS)} file")
    hold = max(1, round(fps))
    frames = [*episode.frames, *[episode.frames[-1]] * hold]
    if suffix == ".gif":
        from PIL import Image

        images = [
            Image.fromarray(f).quantize(colors=255, method=Image.Quantize.FASTOCTREE)
            for f in frames
        ]
        buf = io.BytesIO()
        images[0].save(
            buf, format="GIF", save_all=True, append_images=images[1:], duration=1000 / fps, loop=0
        )
        atomic_write_bytes(out, buf.getvalue())
        return out
    if shutil.which("ffmpeg") is None:
        raise ValueError(f"--out {out}: an MP4 needs ffmpeg on the PATH; write a .gif instead")
    from matplotlib.animation import FFMpegWriter
    from matplotlib.figure import Figure

    h, w = frames[0].shape[:2]
    fig = Figure(figsize=(w / 100, h / 100), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    image = ax.imshow(frames[0])
    writer = FFMpegWriter(fps=fps)
    tmp = out.with_name(f".{out.name}.tmp.mp4")
    with writer.saving(fig, str(tmp), dpi=100):
        for f in frames:
            image.set_data(f)
            writer.grab_frame()
    tmp.replace(out)
    return out
