"""The suite runs numpy at the level its kernels' references were written at (conftest)."""

from __future__ import annotations

import ctypes
import glob
import os

import numpy as np
import numpy._core._multiarray_umath as umath
import pytest

from tests.conftest import ABOVE_AVX2, NUMPY_IMPORTED_FIRST


def _openblas_core() -> str | None:
    """OpenBLAS's kernel type as the library numpy loaded reports it (None: not found)."""
    libs = glob.glob(
        os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs", "*openblas*")
    )
    for path in libs:
        lib = ctypes.CDLL(path)
        for name in ("scipy_openblas_get_corename64_", "openblas_get_corename"):
            if hasattr(lib, name):
                fn = getattr(lib, name)
                fn.restype = ctypes.c_char_p
                return fn().decode()
    return None


def test_numpy_dispatches_no_higher_than_avx2_in_the_suite() -> None:
    assert not NUMPY_IMPORTED_FIRST, "numpy was imported before tests/conftest.py could pin it"
    assert not [f for f in ABOVE_AVX2 if umath.__cpu_features__.get(f)]


def test_openblas_runs_its_haswell_kernels_where_numpy_was_pinned() -> None:
    if not os.environ.get("NPY_DISABLE_CPU_FEATURES"):
        pytest.skip("numpy was not pinned: no dispatch above AVX2 on this host")
    core = _openblas_core()
    assert core is not None and core.lower() == "haswell", core
