"""numpy's and torch's SIMD dispatch held at AVX2, so that a run's numbers do not depend on the CPU.

numpy and torch pick the widest SIMD code they have for the machine. On a CPU with AVX-512
(x86-64-v4) both take AVX-512 paths that round differently in the last bit from those of an AVX2
CPU:

- numpy's float64 ``exp``, ``log``, ``log10`` and ``arctan2`` (``sin``, ``cos`` and ``sqrt`` do
  not differ), the radio model's functions: the same run's returns and SIR differ by about
  1e-14;
- torch's vectorised kernels (``torch.backends.cpu.get_cpu_capability()`` AVX512): MAD3PG's
  distributional critic drifts by about 1e-6 within 16 episodes; MADDPG's family and R-MADDPG
  were found identical.

:func:`hold_dispatch`, called when ``ugvbench`` is imported, sets their own variables before
they are imported: ``NPY_DISABLE_CPU_FEATURES`` to numpy's targets above AVX2 (names a build or
machine lacks are ignored) and, on x86-64, ``ATEN_CPU_CAPABILITY=avx2``; each is left alone
when the user set it or the library is imported already, and every manifest records what was in
force (``versions.numpy_simd``, ``versions.torch_cpu``) and the CPU (``versions.cpu``).

MKL's matrix products keep their own choice. Between AMD CPUs (an AVX2 and an AVX-512 EPYC)
the regression runs and a paper-scale R-MADDPG run were identical with it; on an Intel Xeon
(AVX-512) MKL takes Intel's kernels, which round float32 products differently in the last bit
from those MKL runs on AMD under every ``MKL_CBWR`` and ``MKL_ENABLE_INSTRUCTIONS`` value
tried: the 16-episode regression runs of the learners drift by up to 5e-5 of a column's scale
(the reference policies, which multiply no matrices, are identical). Only
``MKL_CBWR=COMPATIBLE`` is documented as the same on every x86 CPU, at about 5 times the time
of a training-sized product, so it is not held: runs repeat bit for bit on CPUs of one vendor.
"""

from __future__ import annotations

import functools
import os
import platform
import sys

__all__ = [
    "ABOVE_AVX2",
    "NUMPY_ENV",
    "TORCH_ENV",
    "X86",
    "cpu_model",
    "hold_dispatch",
    "numpy_dispatch",
    "torch_dispatch",
]

#: Whether this machine is x86-64, the only one whose targets are held.
X86 = platform.machine().lower() in ("x86_64", "amd64")
#: numpy 2.4's x86 dispatch targets above AVX2 (x86-64-v3).
ABOVE_AVX2 = ("X86_V4", "AVX512_ICL", "AVX512_SPR")
#: numpy's variable, read when numpy is imported.
NUMPY_ENV = "NPY_DISABLE_CPU_FEATURES"
#: torch's variable, read when its first vectorised kernel runs.
TORCH_ENV = "ATEN_CPU_CAPABILITY"


def hold_dispatch() -> list[str]:
    """Hold numpy and torch at AVX2 in this process and those it starts; the variables set
    (none where the user set them or the library is imported already)."""
    held = []
    if "numpy" not in sys.modules and NUMPY_ENV not in os.environ:
        os.environ[NUMPY_ENV] = " ".join(ABOVE_AVX2)
        held.append(NUMPY_ENV)
    if X86 and "torch" not in sys.modules and TORCH_ENV not in os.environ:
        os.environ[TORCH_ENV] = "avx2"
        held.append(TORCH_ENV)
    return held


def numpy_dispatch() -> list[str]:
    """numpy's dispatch targets in force in this process, e.g. ``["X86_V3"]``."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # pragma: no cover - another numpy layout
        return []
    return [t for t in __cpu_dispatch__ if __cpu_features__.get(t)]


def torch_dispatch() -> str:
    """torch's CPU capability in force in this process, e.g. ``"AVX2"``."""
    import torch

    return str(torch.backends.cpu.get_cpu_capability())


@functools.cache
def cpu_model() -> str:
    """The CPU's vendor and model, e.g. ``"GenuineIntel Intel(R) Xeon(R) Processor @ 2.60GHz"``
    (``/proc/cpuinfo``'s first processor on Linux; ``platform.processor()`` elsewhere, or
    ``"unknown"``): where MKL's matrix kernels, and so a run's last bits, may differ (module
    doc). Read once per process."""
    wanted, info = ("vendor_id", "model name"), {}
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() in wanted:
                    info.setdefault(key.strip(), value.strip())
                if len(info) == len(wanted) or not line.strip():  # the first processor's
                    break
    except OSError:
        pass
    return " ".join(info[k] for k in wanted if k in info) or platform.processor() or "unknown"
