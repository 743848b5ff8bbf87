"""Where the kernels' compiled code is cached, and when it is stale.

numba keys a cached kernel on its own source file only: a kernel whose module did not
change is loaded from the cache even when a `jitable` or another kernel it compiles in,
from another module, did (an update that touched only ``sims/jit.py``'s helpers, or
a rounding variant tried in a test). The stale code would then run silently — the very
thing bit-for-bit comparisons between trees must never meet.

The locators here are numba's own (a ``NUMBA_CACHE_DIR`` the user set, the module's
``__pycache__``, the user-wide cache), with a stamp that also covers every module that
can hold what a kernel compiles in: the files of the kernel's own top-level package and
of ``sims`` that use ``sims.jit``. A change to any of them makes numba compile the
kernels of that package again (≈ 15 s once); the set does not depend on which modules a
process imported, so every process agrees on each kernel's stamp.

`sims.jit` hands these classes to numba (``numba.config.CACHE_LOCATOR_CLASSES``) before
it compiles anything; this module imports numba, so only `sims.jit` imports it, then.
"""

from __future__ import annotations

import hashlib
from functools import cache
from pathlib import Path

from numba.core.caching import (
    InTreeCacheLocator,
    UserProvidedCacheLocator,
    UserWideCacheLocator,
)

SIMS = Path(__file__).resolve().parent
JIT = SIMS / "jit.py"  # its own jitables (numpy's small dots) are compiled into kernels

# The ways a module reaches the kernels' helpers (``from sims import jit``, ``from
# sims.jit import kernel``, ``sims.jit.load()``): a file that mentions neither cannot
# hold a kernel, a `jitable` or a C function.
_USES_JIT = (b"sims.jit", b"from sims import jit")


def top_package(source: Path) -> Path | None:
    """The folder of the top-level package ``source`` belongs to (None for a module
    outside any package, whose callees numba's own stamp of the file covers as far as
    they are in it)."""
    folder = source.resolve().parent
    if not (folder / "__init__.py").exists():
        return None
    while (folder.parent / "__init__.py").exists():
        folder = folder.parent
    return folder


@cache
def package_stamp(folder: Path) -> str:
    """A digest of the files under ``folder`` that use `sims.jit` (and of `sims.jit`
    itself): their paths and bytes, in path order."""
    digest = hashlib.sha256()
    for path in sorted(folder.rglob("*.py")):
        text = path.read_bytes()
        if path == JIT or any(use in text for use in _USES_JIT):
            digest.update(path.relative_to(folder).as_posix().encode() + b"\0")
            digest.update(hashlib.sha256(text).digest())
    return digest.hexdigest()


def callee_stamp(source: str) -> tuple[str, ...]:
    """What a kernel in ``source`` can compile in besides its own module: the kernel's
    top-level package and ``sims``, each as `package_stamp`."""
    folders = sorted({top_package(Path(source)) or SIMS, SIMS})
    return tuple(package_stamp(f) for f in folders)


class _WithCallees:
    """A source locator whose stamp is numba's (the kernel's own file) and the
    `callee_stamp` of that file."""

    _py_file: str

    def get_source_stamp(self) -> object:
        return super().get_source_stamp(), callee_stamp(self._py_file)  # type: ignore[misc]


class UserProvided(_WithCallees, UserProvidedCacheLocator):
    """``NUMBA_CACHE_DIR``, when the user set one."""


class InTree(_WithCallees, InTreeCacheLocator):
    """The module's ``__pycache__`` (a checkout, an editable install)."""


class UserWide(_WithCallees, UserWideCacheLocator):
    """The user's cache folder, when ``__pycache__`` cannot be written."""


# numba's setting: its default order, each with the stamp above
LOCATORS = ",".join(f"{__name__}.{c.__name__}" for c in (UserProvided, InTree, UserWide))
