"""Property-based: any value in a spec or on the command line is either accepted and runs, or
refused with an error that names its field, never a traceback (issue 14)."""

from __future__ import annotations

import os
import tempfile
import tomllib
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from ugvbench.algos.maddpg import MADDPGConfig
from ugvbench.cli import app
from ugvbench.experiment.runner import DivergedError, run
from ugvbench.experiment.spec import SpecError, load_spec, plan_runs

from .conftest import SPEC

#: Values of every kind TOML and JSON can hold, the awkward ones included.
VALUES = st.one_of(
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.integers(min_value=-3, max_value=70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-2.0, max_value=2.0),
    st.booleans(),
    st.text(alphabet=st.characters(codec="ascii", categories=["L", "N", "P", "Zs"]), max_size=6),
    st.lists(st.floats(min_value=-1.5, max_value=1.5), max_size=3),
)
SCALE_FIELDS = ["episodes", "seeds", "num_envs", "eval_every", "eval_episodes"]
ALGO_FIELDS = [f.name for f in fields(MADDPGConfig)]
ENV_FIELDS = [
    "n_ugvs",
    "n_bs",
    "n_targets",
    "n_obstacles",
    "mobile_bs",
    "max_steps",
    "ugv_radius",
    "obstacle_radius",
    "spawn_half",
    "bs_start",
    "damping",
    "dt",
    "tx_power_dbm",
    "outage_db",
    "noise_dbm",
    "fading",
    "w_comm",
    "sir_clip_low_db",
    "site_azimuths_deg",
]
#: Where a generated value goes: (table path in the spec, field names, method that runs).
PLACES = st.one_of(
    st.tuples(st.just(("scales", "smoke")), st.sampled_from(SCALE_FIELDS), st.just("random")),
    st.tuples(
        st.just(("scales", "smoke", "algo_overrides")),
        st.sampled_from(ALGO_FIELDS),
        st.just("maddpg"),
    ),
    st.tuples(st.just(("variants", 0, "env")), st.sampled_from(ENV_FIELDS), st.just("random")),
)
SETTINGS = settings(
    max_examples=int(os.environ.get("UGVBENCH_EXAMPLES", "60")),
    deadline=None,
    derandomize="UGVBENCH_EXAMPLES" not in os.environ,  # the same examples in CI as here
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


def _runs_briefly(cfg: Any) -> None:
    """Two episodes of the run as planned: what was accepted must run (a run that diverges,
    as a learning rate near 1 may, fails as such and is stored as failed)."""
    try:
        result = run(replace(cfg, episodes=min(cfg.episodes, 2), num_envs=min(cfg.num_envs, 2)))
    except DivergedError as err:
        assert str(err).startswith("diverged at episode ")
        return
    assert len(result.episodes) == min(cfg.episodes, 2)


@SETTINGS
@given(place=PLACES, value=VALUES)
def test_a_spec_value_is_accepted_and_runs_or_refused_naming_its_field(place, value):
    where, field, method = place
    data = tomllib.loads(SPEC)
    table: Any = data
    for key in where:
        table = table.setdefault(key, {}) if isinstance(key, str) else table[key]
    table[field] = value
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "generated.toml"
        path.write_text(tomli_w.dumps(data))
        try:
            runs = plan_runs(load_spec(str(path)), "smoke", algorithms=[method], seeds=1)
        except SpecError as err:
            assert f".{field} (line " in str(err), str(err)  # the field, where it is
            return
    _runs_briefly(runs[0].config)


CLI_TEXT = st.one_of(
    VALUES.map(lambda v: tomli_w.dumps({"v": v})[4:].strip()),  # TOML's spelling
    st.sampled_from(["Infinity", "-Infinity", "NaN", "null", "true", "1e400", "[[1, 2]]", "{}"]),
    st.text(alphabet=st.characters(codec="ascii", categories=["L", "N", "P"]), max_size=6),
)


@SETTINGS
@given(
    option=st.sampled_from(["--set", "--env"]),
    algo_field=st.sampled_from(ALGO_FIELDS),
    env_field=st.sampled_from(ENV_FIELDS),
    text=CLI_TEXT,
)
def test_a_command_line_value_is_accepted_or_refused_naming_its_field(
    option, algo_field, env_field, text
):
    field = algo_field if option == "--set" else env_field
    method = "maddpg" if option == "--set" else "random"
    with tempfile.TemporaryDirectory() as tmp:
        args = ["train", "--algorithm", method, "--episodes", "2", "--num-envs", "2"]
        args += ["--eval-episodes", "2", "--out", tmp, option, f"{field}={text}"]
        res = CliRunner().invoke(app, args)
    assert "Traceback" not in res.output
    assert res.exit_code in (0, 2), (res.exit_code, res.output, res.exception)
    if res.exit_code == 2:
        said = " ".join(res.output.split())
        assert said.startswith("error: ") and field in said, said
