"""The numerics the suite runs under, set before anything imports numpy.

The compiled kernels (`sims.jit`) are held bit for bit to the numpy code they replaced as
numpy computes it with its AVX2 loops (dispatch level X86_V3) and OpenBLAS's Haswell
kernels: the hosts they were written on. On a CPU with AVX-512, numpy dispatches `power`,
`einsum` and the small products to AVX-512 loops and OpenBLAS to its SkylakeX kernels,
which round some inputs differently (1 ulp), so those tests would fail on numpy's side of
the comparison, not the kernel's. The suite therefore runs numpy at the AVX2 level on every
host that has more (`test_numerics`). Users' runs are not pinned: recorded data are
bit-identical within a machine, not across CPU generations (benchmarks/README.md).
"""

from __future__ import annotations

import os
import subprocess
import sys

# numpy's dispatch targets above X86_V3 (numpy >= 2.4 names); those this host has are disabled
ABOVE_AVX2 = ("X86_V4", "AVX512_ICL", "AVX512_SPR")
NUMPY_IMPORTED_FIRST = "numpy" in sys.modules


def _found_above_avx2() -> list[str]:
    """The targets of ``ABOVE_AVX2`` numpy would use here, asked of a fresh interpreter (this
    one must not import numpy before the pin; disabling a target the host lacks is an error)."""
    probe = (
        "import numpy._core._multiarray_umath as m;"
        f"print(' '.join(f for f in {ABOVE_AVX2!r} if m.__cpu_features__.get(f)))"
    )
    env = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=env, check=True
    )
    return out.stdout.split()


if not NUMPY_IMPORTED_FIRST and "NPY_DISABLE_CPU_FEATURES" not in os.environ:
    _above = _found_above_avx2()
    if _above:
        os.environ["NPY_DISABLE_CPU_FEATURES"] = " ".join(_above)
        os.environ.setdefault("OPENBLAS_CORETYPE", "Haswell")
