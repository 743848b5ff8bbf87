"""Compiled kernels for the per-control-period hot path (issue 21 (b)), in one place.

A re-plan walks its whole path through the IK and thins it against the obstacles
within one control period, dozens of times a second when an operator co-drives
(`atvs_study.modes.replanning`); in Python those loops cost several times the physics.
The hydraulic drive runs its valve line and velocity source on every physics substep
(`sims.motors`), where a handful of numpy calls on a few joints cost as much as the
step itself. The module lives in ``sims`` because both packages compile kernels and
``sims`` may not import the study (DESIGN.md). The few functions that earn it are
compiled with numba, under four rules:

* **Bit for bit the Python they replace.** No ``fastmath`` (it would let LLVM reorder
  sums and fuse multiply-adds), every sum written in the order numpy or Python adds it,
  and ``math.sin``/``math.cos`` call the same C library as CPython: a compiled kernel
  gives the very same floats, so recorded trials re-simulate exactly. Each kernel has a
  test against the formula it replaces.
* **Loaded when first needed.** Importing numba and loading the cached kernels costs
  about 1.1 s of CPU, which a process that never plans (``atvs validate``, ``atvs
  modes``) must not pay only because it imports the modes. So numba is imported here,
  in `load`, and nowhere else: `kernel` and `jitable` just note their function, and
  `load` compiles every kernel noted so far (or loads it from numba's on-disk cache,
  ``cache=True``) the first time a kernel is called — or earlier, when the caller asks
  for it. A module imported after the load has its kernels compiled as they are
  defined, so a `jitable` stands above the kernels that call it.
* **Loaded before the first control period.** Kernels carry their signature, so `load`
  compiles them whole, never inside a call; `atvs_study.modes.make_arbiter` calls it
  while it builds a trial, so no trial's control period waits for numba.
* **One source for the math.** A small pure function shared by Python callers and
  kernels is marked `jitable`: Python runs it as written, a kernel compiles it in. A
  rare branch that needs numpy's own routines (a pseudo-inverse at a singular pose)
  runs them through `objmode`, which is a no-op outside a kernel.

A kernel may also call an engine's C functions by their symbols (`c_function`): the
loader's physics substeps call Chipmunk's as pymunk's cffi layer does, without a
Python call per function and substep.

On a fresh checkout the first load compiles every kernel (≈ 15 s of CPU). Processes that
start together and load the same kernels (a dry run's pool workers) share that work with
`load_shared`: each compiles the kernels it takes from a common `SharedCompile` into
numba's on-disk cache and then loads the others from there. numba writes each cache file
through a temporary file renamed into place, and a reader that finds an index entry
whose file is not there yet compiles the kernel itself, so no order of two processes can
load a half-written kernel; sharing only keeps them from compiling the same one twice.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable
from functools import update_wrapper
from typing import TYPE_CHECKING, Any, TypeVar, cast

if TYPE_CHECKING:
    from multiprocessing.context import BaseContext

F = TypeVar("F", bound=Callable[..., Any])

__all__ = [
    "IN_1D",
    "IN_2D",
    "SharedCompile",
    "c_function",
    "dot2",
    "dot3",
    "dot_fused",
    "einsum_row3",
    "einsum_rows_known",
    "jitable",
    "kernel",
    "load",
    "load_shared",
    "objmode",
]

# A kernel's float array input in its signature: any layout, and read-only, which a
# writable array matches as well (a `Plan` keeps its arc lengths read-only; a signature
# of ``f8[:]`` refuses them)
IN_1D = "Array(f8, 1, 'A', readonly=True)"
IN_2D = "Array(f8, 2, 'A', readonly=True)"

_jitables: list[Callable[..., Any]] = []
_kernels: list[_Kernel] = []
_c_functions: list[_CFunction] = []
_loaded = False
_prepared = False  # numba imported, objmode typed, C functions bound, jitables registered
_lock = threading.RLock()  # a live session may plan from more than one thread


class _Kernel:
    """A kernel's Python function and signature until `load` compiles it; calling it
    loads the kernels first if nothing has yet. Once compiled, the kernel's own name in
    its module is the compiled function itself: the calls from there (all but a
    test's) then cost what they did when the kernels compiled on import, not this
    stand-in's extra Python call (≈ 1 µs, 15 a period of the replanning forwarder)."""

    def __init__(self, fn: Callable[..., Any], signature: str) -> None:
        update_wrapper(self, fn)
        self.py_func = fn
        self.signature = signature
        self.compiled: Callable[..., Any] | None = None

    def __call__(self, *args: Any) -> Any:
        if self.compiled is None:
            load()
        return self.compiled(*args)  # type: ignore[misc]

    def compile(self) -> None:
        import numba

        self.compiled = numba.njit(self.signature, cache=True, fastmath=False, nogil=True)(
            self.py_func
        )
        module = vars(sys.modules[self.py_func.__module__])
        if module.get(self.py_func.__name__) is self:
            module[self.py_func.__name__] = self.compiled


def kernel(signature: str) -> Callable[[F], F]:
    """``fn`` compiled for ``signature`` (by `load`), cached on disk, without fast-math."""

    def wrap(fn: F) -> F:
        k = _Kernel(fn, signature)
        with _lock:
            _kernels.append(k)
            if _loaded:  # a module imported after the load: compiled now, as before
                k.compile()
                return cast(F, k.compiled)
        return cast(F, k)

    return wrap


class _CFunction:
    """A C function for kernels until `load` binds it: ``symbol`` of the shared library
    ``library`` with the numba ``signature``; `bind` makes the library's symbols
    visible to numba's linker and puts numba's declaration of the function in place of
    this stand-in in ``module``. The declaration names the symbol, not an address, so
    the kernels that call it are cached like any other and linked again in each
    process."""

    def __init__(self, module: str, symbol: str, signature: str, library: str) -> None:
        self.module, self.symbol, self.signature, self.library = module, symbol, signature, library

    def __call__(self, *args: Any) -> Any:
        raise TypeError(f"{self.symbol} is called from kernels only")

    def bind(self) -> Any:
        from llvmlite import binding
        from numba import types
        from numba.core import sigutils

        # the library is the one Python loaded already (same path): its symbols are
        # made global, no second copy of the engine's state is made; none for an LLVM
        # intrinsic (``llvm.*``), which LLVM itself provides
        if self.library:
            binding.load_library_permanently(self.library)
        args, ret = sigutils.normalize_signature(self.signature)
        declared = types.ExternalFunction(self.symbol, ret(*args))
        module = vars(sys.modules[self.module])
        for name, value in list(module.items()):
            if value is self:
                module[name] = declared
        return declared


def c_function(module: str, symbol: str, signature: str, library: str) -> Any:
    """C function ``symbol`` of ``library`` for the kernels of ``module`` (its
    ``__name__``), typed by the numba ``signature``; bound by `load` before the kernels
    compile. Only kernels may call it."""
    f = _CFunction(module, symbol, signature, library)
    with _lock:
        _c_functions.append(f)
        if _prepared:  # a module imported after the load: bound now
            return f.bind()
    return f


def jitable(fn: F) -> F:
    """``fn`` as written when Python calls it, compiled into the kernels that call it."""
    with _lock:
        _jitables.append(fn)
        if _prepared:
            _register(fn)
    return fn


def load() -> None:
    """Import numba and compile (or load from the cache) every kernel noted so far; the
    kernels noted later are compiled as they are noted. Calling it again does nothing."""
    global _loaded
    with _lock:
        if _loaded:
            return
        _prepare()
        for k in _kernels:
            if k.compiled is None:  # `load_shared` may have compiled some already
                k.compile()
        _loaded = True


def _prepare() -> None:
    """What every kernel's compile needs first, once a process."""
    global _prepared
    if _prepared:
        return
    import numba

    from sims import jit_cache

    if not numba.config.CACHE_LOCATOR_CLASSES:  # a user's own choice of locators stays
        numba.config.CACHE_LOCATOR_CLASSES = jit_cache.LOCATORS  # stale callees detected
    _type_objmode()
    for f in _c_functions:  # before the kernels that call them
        f.bind()
    for fn in _jitables:  # before the kernels that compile them in
        _register(fn)
    _prepared = True


class SharedCompile:
    """The kernels' numbers handed out among processes that load the same kernels at the
    same time, and a count of those compiled. The process that starts the others makes
    it from their multiprocessing context and passes it to each as it starts (it is
    shared memory, which travels only then); each then calls `load_shared`.

    A kernel's number is its place among the kernels sorted by module and name, so
    processes that imported the same modules in another order still agree on it."""

    def __init__(self, context: BaseContext) -> None:
        self._counts = context.Array("q", 2)  # [numbers handed out, kernels compiled]

    def take(self) -> int:
        """The next kernel number no process has taken (past the last: none left)."""
        with self._counts.get_lock():
            number = self._counts[0]
            self._counts[0] = number + 1
        return number

    def compiled(self) -> None:
        """One more kernel is in the cache (numba saves it before its compile returns)."""
        with self._counts.get_lock():
            self._counts[1] += 1

    def done(self) -> int:
        """How many kernels are in the cache so far, over all processes."""
        with self._counts.get_lock():
            return int(self._counts[1])


# How long `load_shared` waits for another process's kernels without seeing one more
# arrive: far above one kernel's compile (≤ 1.5 s of CPU, a few times that on a busy
# host), so only a process that died or hangs is given up on; then this one compiles
# whatever is still missing itself.
STALL_SECONDS = 60.0


def load_shared(share: SharedCompile, *, stall: float = STALL_SECONDS) -> None:
    """`load`, with the compiling shared among the processes that hold ``share``: this
    one compiles the kernels it takes into numba's cache until none is left, waits
    until the others' are there too, then loads them from the cache. The kernels are
    the very ones `load` would give (numba's cache holds compiled code, not a variant
    of it); only who compiles which changes."""
    with _lock:
        if _loaded:
            return
        _prepare()
        kernels = sorted(_kernels, key=_kernel_name)
        while (number := share.take()) < len(kernels):
            try:
                if kernels[number].compiled is None:
                    kernels[number].compile()  # saved to the cache as it compiles
            finally:  # a kernel that fails is the others' to retry: none waits for it
                share.compiled()
        _wait_for(share, len(kernels), stall)
    load()


def _kernel_name(k: _Kernel) -> tuple[str, str]:
    return k.py_func.__module__, k.py_func.__qualname__


def _wait_for(share: SharedCompile, total: int, stall: float) -> None:
    """Until ``total`` kernels are compiled, or none more came for ``stall`` seconds."""
    seen, since = share.done(), time.monotonic()
    while seen < total:
        time.sleep(0.02)
        now = share.done()
        if now != seen:
            seen, since = now, time.monotonic()
        elif time.monotonic() - since > stall:
            return


def _register(fn: Callable[..., Any]) -> None:
    from numba.extending import register_jitable

    register_jitable(fn)  # returns ``fn`` itself: Python callers keep the plain function


class _ObjMode:
    """numba's ``objmode`` without importing numba: outside a kernel a no-op context
    manager, as numba's own is; inside one, numba types it as a context manager
    (`_type_objmode`), finds it as the with-block's by its ``mutate_with_body`` and
    lifts the body to object mode through numba's own."""

    is_callable = True  # numba's ContextManager type: ``objmode(out=...)`` is a call

    def __call__(self, *args: Any, **kwargs: Any) -> _ObjMode:
        return self

    def __enter__(self) -> None:
        pass

    def __exit__(self, *exc: object) -> None:
        pass

    def mutate_with_body(self, *args: Any, **kwargs: Any) -> Any:
        from numba import objmode as numba_objmode

        return numba_objmode.mutate_with_body(*args, **kwargs)


objmode = _ObjMode()


def _type_objmode() -> None:
    from numba import types
    from numba.extending import typeof_impl

    typeof_impl.register(_ObjMode)(lambda val, c: types.ContextManager(val))


# -- numpy's small dot products, as this host's numpy adds them ---------------------------
# A kernel that replaces ``a @ b`` or ``v.dot(v)`` on 2- or 3-vectors must add the products
# as numpy's BLAS does here, and that differs between CPUs: OpenBLAS's Haswell kernels (an
# AVX2 host, and the test suite's pin) add each rounded product to a running sum from
# zero, its SkylakeX kernels (AVX-512) fuse each product into the running sum, one
# rounding per term (an FMA chain from zero). `dot_fused` asks numpy which, once a
# process; the kernels take the answer as an argument (so their cache holds on both) and
# add by `dot2`/`dot3`. Only kernels may call those: the fused multiply-add is LLVM's.
_fma = c_function(__name__, "llvm.fma.f64", "f8(f8, f8, f8)", "")

_fused: list[bool] = []


def dot_fused() -> bool:
    """Whether numpy's dot of small float64 vectors fuses each product into its running sum
    on this host (True) or adds the rounded products in order (False). The probe's second
    product, (1 + 2⁻²⁷)², is 1 + 2⁻²⁶ + 2⁻⁵⁴: rounded before it is added to −1 the 2⁻⁵⁴
    is lost, fused it is kept. A BLAS that adds in yet another order answers False (in
    order), and the kernels then differ from numpy there in the last bit of some sums,
    which `tests/sims/test_jit_dot.py` reports; no host seen so far does."""
    if not _fused:
        import numpy as np

        x = 1.0 + 2.0**-27
        got = float(np.array([-1.0, x, 0.0]) @ np.array([1.0, x, 0.0]))
        _fused.append(got == 2.0**-26 + 2.0**-54)
    return _fused[0]


@jitable
def _add_product(fused, acc, a, b):
    """``acc + a·b`` as numpy's dot adds one term (`dot_fused`)."""
    return _fma(a, b, acc) if fused else acc + a * b


@jitable
def dot2(fused, a0, a1, b0, b1):
    """numpy's dot of (a0, a1) and (b0, b1) on this host (`dot_fused`), from zero."""
    return _add_product(fused, _add_product(fused, 0.0, a0, b0), a1, b1)


@jitable
def dot3(fused, a0, a1, a2, b0, b1, b2):
    """numpy's dot of (a0, a1, a2) and (b0, b1, b2) on this host (`dot_fused`), from zero."""
    acc = _add_product(fused, _add_product(fused, 0.0, a0, b0), a1, b1)
    return _add_product(fused, acc, a2, b2)


# numpy's einsum("ij,ij->i") over three columns (a row's dot product, `closest_point`'s
# feet) adds each row's rounded products as a SIMD reduction does: the first and the
# third, then the second, onto the zero the output starts from, at numpy's AVX-512 and
# AVX2 levels alike. `einsum_rows_known` checks it once a process; where it does not hold,
# the caller keeps numpy's einsum.
_einsum_known: list[bool] = []


def einsum_rows_known() -> bool:
    """Whether numpy's einsum("ij,ij->i") of three columns adds as `einsum_row3` here. The
    probe's row, (1, 2⁻⁵³, −1): in order 1 + 2⁻⁵³ rounds to 1 and the sum is 0; the first
    and third first leave 2⁻⁵³; and a row of −0 products must come out +0."""
    if not _einsum_known:
        import numpy as np

        a = np.array([[1.0, 2.0**-53, -1.0], [-0.0, -0.0, -0.0]])
        got = np.einsum("ij,ij->i", a, np.ones((2, 3))).tolist()
        _einsum_known.append(got[0] == 2.0**-53 and math.copysign(1.0, got[1]) == 1.0)
    return _einsum_known[0]


@jitable
def einsum_row3(a0, a1, a2, b0, b1, b2):
    """One row of numpy's einsum("ij,ij->i") of three columns (`einsum_rows_known`)."""
    return 0.0 + ((a0 * b0 + a2 * b2) + a1 * b1)
