"""numpy's SIMD dispatch is held below AVX-512 when ugvbench is imported, so that the radio
model's float64 functions round as on any x86-64 CPU; a user's own choice is kept."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy  # noqa: F401  (imported before the calls below, as in a user's session)

from ugvbench.simd import ABOVE_AVX2, ENV, hold_numpy_dispatch, numpy_dispatch

# the radio model's functions over fixed inputs, as bytes' sha256, and the targets in force
PROBE = """
import hashlib, json, sys
{first}
import numpy as np
from ugvbench.simd import numpy_dispatch
x = np.linspace(-30.0, 30.0, 100_003)
y = np.linspace(1e-3, 50.0, 100_003)
out = [np.exp(x), np.log(y), np.log10(y), np.arctan2(x, y), np.sin(x), np.cos(x)]
digest = hashlib.sha256(b"".join(a.tobytes() for a in out)).hexdigest()
print(json.dumps({{"digest": digest, "targets": numpy_dispatch()}}))
"""


def _probe(first: str, env: dict[str, str]) -> dict:
    clean = {k: v for k, v in os.environ.items() if k != ENV}
    code = PROBE.format(first=first)
    done = subprocess.run(
        [sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_importing_ugvbench_gives_the_baseline_cpus_numbers():
    held = _probe("import ugvbench", {})
    # numpy with every dispatch target above its x86-64 baseline disabled: any such CPU's path
    baseline = _probe("", {ENV: " ".join(("X86_V3", *ABOVE_AVX2))})
    assert held["digest"] == baseline["digest"]
    assert not set(held["targets"]) & set(ABOVE_AVX2)


def test_numpy_imported_first_or_the_users_setting_is_kept():
    first = _probe("import numpy, ugvbench", {})
    alone = _probe("", {})
    assert first == alone  # numpy chose before ugvbench could: its widest paths, recorded
    mine = _probe("import ugvbench", {ENV: ""})
    assert mine == alone
    before = os.environ.get(ENV)
    assert "numpy" in sys.modules and hold_numpy_dispatch() is False  # too late here: no change
    assert os.environ.get(ENV) == before
    assert set(numpy_dispatch()) <= set(alone["targets"]) | set(mine["targets"])
