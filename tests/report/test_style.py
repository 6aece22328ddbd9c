"""Figures are written into their folder only: a link planted at a figure's name is replaced,
never written through, and a figure folder that is a symbolic link is refused."""

from __future__ import annotations

import os

import pytest
from typer.testing import CliRunner

from ugvbench.cli import app
from ugvbench.experiment.run_files import WriteError
from ugvbench.report.style import new_figure, save_figure


def test_a_figure_replaces_a_planted_link_and_refuses_a_linked_folder(tmp_path):
    victim = tmp_path / "elsewhere" / "victim.png"
    victim.parent.mkdir()
    victim.write_bytes(b"precious")
    out = tmp_path / "figures"
    out.mkdir()
    (out / "fig.png").symlink_to(victim)
    os.link(victim, out / "fig.pdf")
    paths = save_figure(new_figure(), out, "fig", ("png", "pdf"))
    assert victim.read_bytes() == b"precious" and victim.stat().st_nlink == 1
    assert [p.name for p in paths] == ["fig.png", "fig.pdf"] and not paths[0].is_symlink()
    assert paths[0].read_bytes()[:4] == b"\x89PNG" and paths[1].read_bytes()[:4] == b"%PDF"
    assert sorted(p.name for p in out.iterdir()) == ["fig.pdf", "fig.png"]  # no temp file left
    linked = tmp_path / "linked"
    linked.symlink_to(victim.parent, target_is_directory=True)
    with pytest.raises(WriteError, match=r"linked: a symbolic link"):
        save_figure(new_figure(), linked, "victim", ("png",))
    assert victim.read_bytes() == b"precious"


def test_render_report_and_train_refuse_an_output_folder_that_is_a_link(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    results = tmp_path / "results"
    (results / "tiny").mkdir(parents=True)
    (results / "tiny" / "store.json").write_text("{}")
    (results / "report").symlink_to(elsewhere, target_is_directory=True)  # planted
    for args in (
        ["render", "radio-map", "--format", "png", "--out", str(results / "report")],
        ["report", "tiny", "--results", str(results)],  # its default --out: RESULTS/report
        ["train", "--algorithm", "random", "--out", str(results / "report")],
    ):
        res = CliRunner().invoke(app, args)
        out = " ".join(res.output.split())
        assert res.exit_code == 2 and "Traceback" not in res.output, res.output
        assert f"{results / 'report'}: a symbolic link (to {elsewhere})" in out, out
        assert not any(elsewhere.iterdir())  # nothing written there


@pytest.mark.parametrize("fmt", ["png", "pdf", "svg"])
def test_the_same_figure_gives_the_same_bytes_at_any_time(tmp_path, fmt, monkeypatch):
    import time

    def draw(out):
        fig = new_figure()
        fig.add_subplot().plot([0, 1], [1, 0])
        return save_figure(fig, out, "fig", (fmt,))[0].read_bytes()

    first = draw(tmp_path / "a")
    later = time.time() + 86_400 * 400  # a year and a month later
    monkeypatch.setattr(time, "time", lambda: later)
    assert draw(tmp_path / "b") == first
