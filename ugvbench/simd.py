"""numpy's SIMD dispatch held below AVX-512, so that a run's numbers do not depend on the CPU.

numpy picks, at import, the widest SIMD code its build has for the machine. On a CPU with
AVX-512 (x86-64-v4), its float64 ``exp``, ``log``, ``log10`` and ``arctan2`` take AVX-512 paths
that round differently in the last bit from those of an AVX2 or older CPU (``sin``, ``cos`` and
``sqrt`` do not). The radio model is made of these functions, so the same run made on the two
kinds of CPU gives returns and SIR apart by about 1e-14 (the learners' float32 inputs round it
away: the updates and weights stay identical). :func:`hold_numpy_dispatch`, called when
``ugvbench`` is imported, disables numpy's dispatch targets above AVX2 through numpy's own
``NPY_DISABLE_CPU_FEATURES`` (read once, at numpy's import), unless the user set it; a process
that imported numpy before ugvbench keeps numpy's choice, and every manifest records the targets
in force (``versions.numpy_simd``). Names a build or machine does not have are ignored by numpy.
"""

from __future__ import annotations

import os
import sys

__all__ = ["ABOVE_AVX2", "ENV", "hold_numpy_dispatch", "numpy_dispatch"]

#: numpy 2.4's x86 dispatch targets above AVX2 (x86-64-v3).
ABOVE_AVX2 = ("X86_V4", "AVX512_ICL", "AVX512_SPR")
#: numpy's variable, read when numpy is imported.
ENV = "NPY_DISABLE_CPU_FEATURES"


def hold_numpy_dispatch() -> bool:
    """Disable numpy's targets above AVX2 for this process and those it starts, unless numpy
    is imported already or the user chose ``NPY_DISABLE_CPU_FEATURES``; whether it did."""
    if "numpy" in sys.modules or ENV in os.environ:
        return False
    os.environ[ENV] = " ".join(ABOVE_AVX2)
    return True


def numpy_dispatch() -> list[str]:
    """numpy's dispatch targets in force in this process, e.g. ``["X86_V3"]``."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # pragma: no cover - another numpy layout
        return []
    return [t for t in __cpu_dispatch__ if __cpu_features__.get(t)]
