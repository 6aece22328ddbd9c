"""The command line lists only the commands that exist."""

import typer
from typer.testing import CliRunner

from ugvbench.cli import app


def test_help_lists_the_existing_commands_only():
    commands = set(typer.main.get_command(app).commands)
    assert commands == {"render", "bench", "train", "list", "plan", "run", "status", "report"}
    res = CliRunner().invoke(app, ["--help"])
    assert res.exit_code == 0
    for cmd in commands:
        assert f" {cmd} " in res.output


def test_render_writes_the_figures_and_refuses_a_bad_format(tmp_path):
    res = CliRunner().invoke(
        app, ["render", "radio-map", "--out", str(tmp_path), "--format", "png"]
    )
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fig02-radio-map.png",
        "fig04-site-layout.png",
    ]
    res = CliRunner().invoke(
        app, ["render", "radio-map", "--out", str(tmp_path), "--format", "bmpx"]
    )
    assert res.exit_code != 0
    assert "bmpx" in res.output and "Traceback" not in res.output
