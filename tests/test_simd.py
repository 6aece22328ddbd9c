"""numpy's and torch's SIMD dispatch are held at AVX2 when ugvbench is imported, so that the
radio model's float64 functions and the learners' float32 kernels round as on an AVX2 CPU; a
user's own choice is kept."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy  # noqa: F401  (imported before the calls below, as in a user's session)
import pytest

from ugvbench.simd import (
    ABOVE_AVX2,
    NUMPY_ENV,
    TORCH_ENV,
    X86,
    hold_dispatch,
    numpy_dispatch,
    torch_dispatch,
)

# the radio model's functions and a distributional critic's kernels over fixed inputs, as the
# sha256 of their bytes, and the targets in force
PROBE = """
import hashlib, json
{first}
import numpy as np
import torch
from ugvbench.simd import numpy_dispatch, torch_dispatch
x = np.linspace(-30.0, 30.0, 100_003)
y = np.linspace(1e-3, 50.0, 100_003)
out = [np.exp(x), np.log(y), np.log10(y), np.arctan2(x, y), np.sin(x), np.cos(x)]
t = torch.from_numpy(x.astype(np.float32))[: 51 * 1960].reshape(-1, 51)  # 51 atoms
out += [torch.log_softmax(t, -1).numpy(), torch.softmax(t / 9, -1).numpy()]
digest = hashlib.sha256(b"".join(a.tobytes() for a in out)).hexdigest()
print(json.dumps({{"digest": digest, "numpy": numpy_dispatch(), "torch": torch_dispatch()}}))
"""


def _probe(first: str, env: dict[str, str]) -> dict:
    clean = {k: v for k, v in os.environ.items() if k not in (NUMPY_ENV, TORCH_ENV)}
    code = PROBE.format(first=first)
    done = subprocess.run(
        [sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.mark.skipif(not X86, reason="the held targets are x86-64's")
def test_importing_ugvbench_gives_an_avx2_cpus_numbers():
    held = _probe("import ugvbench", {})
    # numpy and torch told to use nothing above AVX2: an AVX2 CPU's paths
    avx2 = _probe("", {NUMPY_ENV: " ".join(ABOVE_AVX2), TORCH_ENV: "avx2"})
    assert held == avx2
    assert not set(held["numpy"]) & set(ABOVE_AVX2) and held["torch"] in ("AVX2", "DEFAULT")


@pytest.mark.slow
def test_libraries_imported_first_or_the_users_setting_are_kept():
    alone = _probe("", {})
    assert _probe("import numpy, torch, ugvbench", {}) == alone  # they chose before ugvbench
    assert _probe("import ugvbench", {NUMPY_ENV: "", TORCH_ENV: "default" if X86 else ""}) == (
        _probe("", {NUMPY_ENV: "", TORCH_ENV: "default" if X86 else ""})
    )
    before = {k: os.environ.get(k) for k in (NUMPY_ENV, TORCH_ENV)}
    assert hold_dispatch() == []  # numpy and torch are imported in this process: too late
    assert {k: os.environ.get(k) for k in (NUMPY_ENV, TORCH_ENV)} == before
    assert set(numpy_dispatch()) <= set(alone["numpy"]) and torch_dispatch()
