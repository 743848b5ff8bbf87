"""A cached kernel is compiled again when what it compiles in changed in another module
(`sims.jit_cache`), and is still loaded from the cache when nothing did.

A throw-away package in a temporary folder: a `jitable` in one module, a kernel calling
it in another; each step runs in a fresh interpreter (this process may have loaded
numba already), with the package's own ``__pycache__`` as numba's cache.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

HELPER = """from sims import jit


@jit.jitable
def bump(x):
    return x + {step}
"""

KERNEL = """from sims import jit
from stalepkg.helper import bump


@jit.kernel("f8(f8)")
def run(x):
    return bump(x)
"""

# the kernel's answer for 1.0 and whether numba took it from the cache
PROBE = (
    "import json\n"
    "from sims import jit\n"
    "import stalepkg.kern as k\n"
    "jit.load()\n"
    "print(json.dumps([k.run(1.0), sum(k.run.stats.cache_hits.values())]))\n"
)


def _probe(root: Path, locators: str | None) -> tuple[float, int]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CACHE")}
    env["PYTHONPATH"] = f"{root}{os.pathsep}{REPO}"
    if locators is not None:
        env["NUMBA_CACHE_LOCATOR_CLASSES"] = locators
    done = subprocess.run(
        [sys.executable, "-c", PROBE],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    value, hits = json.loads(done.stdout.splitlines()[-1])
    return value, hits


def _package(root: Path, step: float) -> None:
    pkg = root / "stalepkg"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "kern.py").write_text(KERNEL)
    (pkg / "helper.py").write_text(HELPER.format(step=step))


def test_a_change_to_a_callee_in_another_module_compiles_the_kernel_again(
    tmp_path: Path,
) -> None:
    _package(tmp_path, 1.0)
    assert _probe(tmp_path, None) == (2.0, 0)  # compiled, then saved
    assert _probe(tmp_path, None) == (2.0, 1)  # nothing changed: from the cache
    _package(tmp_path, 2.0)  # only the callee's module changes
    assert _probe(tmp_path, None) == (3.0, 0)
    assert _probe(tmp_path, None) == (3.0, 1)


def test_numbas_own_locator_alone_would_load_the_stale_kernel(tmp_path: Path) -> None:
    # the hazard the stamp is for, shown with numba's in-tree locator and its stamp of
    # the kernel's own file (so the test above is not passing for another reason)
    _package(tmp_path, 1.0)
    assert _probe(tmp_path, "InTreeCacheLocator") == (2.0, 0)
    _package(tmp_path, 2.0)
    assert _probe(tmp_path, "InTreeCacheLocator") == (2.0, 1)
