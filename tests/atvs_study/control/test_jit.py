"""When the compiled kernels load (`sims.jit`): not for a command that never
plans, and before a trial's first control period for one that does.

Each check runs in a fresh interpreter, since this test process may have loaded numba
already; the kernels' results are held to their Python formulas by the tests of the
modules that define them (test_kinematics, test_planner, test_trajectory).
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]


def _run(code: str) -> str:
    done = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO), "SDL_VIDEODRIVER": "dummy"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()[-1]


def test_commands_that_never_plan_do_not_import_numba() -> None:
    # `atvs validate` builds the protocol's system and checks every condition's mode
    # parameters, `atvs modes` lists the registry: both import every mode and the
    # planner, neither plans
    out = _run(
        "import sys\n"
        "from atvs_study.cli import main\n"
        "for argv in (['validate', 'protocols/pilot-forwarder.toml'], ['modes']):\n"
        "    sys.argv = ['atvs', *argv]\n"
        "    try:\n"
        "        main()\n"
        "    except SystemExit as e:\n"
        "        assert not e.code, e.code\n"
        "import atvs_study.modes, atvs_study.control.planner, atvs_study.tasks\n"
        "print('numba' in sys.modules)\n"
    )
    assert out == "False"


def test_building_a_trial_loads_every_kernel() -> None:
    # the first re-plan runs in the trial's first periods; the load (≈ 1 s of CPU) must
    # come before them, while the trial is built
    out = _run(
        "import sys\n"
        "import sims\n"
        "from sims import jit\n"
        "from atvs_study.goal import TaskGoal\n"
        "from atvs_study.modes import make_arbiter\n"
        "system = sims.make('loader2d-v1')\n"
        "before = 'numba' in sys.modules\n"
        "make_arbiter(system, 'manual', {}, goal=TaskGoal(source='store_a', target='store_b'))\n"
        "import numba\n"
        "from atvs_study.control import kinematics, path_caps, planner, trajectory\n"
        "kernels = [kinematics._walk, planner._thin, path_caps._speed_cap, trajectory._closest]\n"
        "compiled = all(isinstance(k, numba.core.registry.CPUDispatcher) for k in kernels)\n"
        "print(before, compiled, all(k.compiled is not None for k in jit._kernels))\n"
    )
    # each kernel's name in its module is now the compiled function (no stand-in call)
    assert out.split() == ["False", "True", "True"]


def test_kernels_of_a_module_imported_after_the_load_compile_as_it_is_imported() -> None:
    out = _run(
        "from sims import jit\n"
        "jit.load()\n"
        "import numpy as np\n"
        "from atvs_study.control import path_caps, planner, timing\n"
        "s = 0.25 * np.arange(11.0)\n"
        "d1, _, _ = timing.derivatives(s, np.column_stack([s * s, 3.0 * s]))\n"
        "kinds = [type(k).__name__ for k in (path_caps._speed_cap, planner._thin)]\n"
        "print(*kinds, d1[5, 0], d1[5, 1])\n"
    )
    assert out.split() == ["CPUDispatcher", "CPUDispatcher", "2.5", "3.0"]


def test_no_kernel_shares_its_module_with_ruckig() -> None:
    # numba keeps a kernel's module globals alive to the end of the process; ruckig's
    # (nanobind) objects among them outlive nanobind's check at exit, which prints
    # "nanobind: leaked ..." after every run that timed a path (`path_caps`)
    import atvs_study.modes  # noqa: F401  (every kernel module)
    from sims import jit

    for k in jit._kernels:
        held = {type(v).__module__ for v in k.py_func.__globals__.values()}
        held |= {getattr(v, "__module__", "") for v in k.py_func.__globals__.values()}
        assert not any(m.startswith("ruckig") for m in held), k.py_func.__qualname__


# A module of small kernels for the shared-compile tests, written into a test folder so
# that numba's cache (NUMBA_CACHE_DIR, also there) starts empty as on a fresh checkout.
# `child` is what each process runs: it waits until both are there, loads the kernels
# sharing the work, and reports for each kernel whether it compiled it or took it from
# the cache, and what the kernel returns.
_SHARED_MODULE = """
from sims.jit import jitable, kernel, load_shared


@jitable
def _scaled(x, k):
    return k * x + 1.0

{kernels}

def child(share, ready, out, stall):
    ready.wait(60)
    load_shared(share, stall=stall)
    import sys
    from sims import jit
    report = []
    for k in jit._kernels:
        if k.py_func.__module__ != __name__:  # sims' own kernels, imported with sims
            continue
        stats = k.compiled.stats
        report.append((
            k.py_func.__name__,
            sum(stats.cache_misses.values()),
            sum(stats.cache_hits.values()),
            getattr(sys.modules[__name__], k.py_func.__name__) is k.compiled,
            k.compiled(3.0),
        ))
    out.put(report)
"""
_KERNEL = """
@kernel("f8(f8)")
def k{i}(x):
    total = 0.0
    for j in range({i} + 2):
        total += _scaled(x, {i}.0 + j)
    return total
"""
# one kernel is long (≈ 1 s to compile), so the process that did not take it runs out of
# kernels first and must wait for it rather than compile it too
_SLOW_KERNEL = """
@kernel("f8(f8)")
def k{i}(x):
    total = 0.0
{body}
    return total
"""
_SLOW_LINES = 300
_N_KERNELS = 8


def _kernel_source(i: int) -> str:
    if i < _N_KERNELS - 1:
        return _KERNEL.format(i=i)
    body = "\n".join(f"    total += _scaled(x, {j}.0)" for j in range(_SLOW_LINES))
    return _SLOW_KERNEL.format(i=i, body=body)


def _shared_load(tmp_path: Path, *, processes: int, lost: int = 0, stall: float = 60.0) -> str:
    """``processes`` fresh processes loading `_SHARED_MODULE`'s kernels with one share;
    ``lost`` kernel numbers are taken first by a process that then never compiles them
    (one that died). Prints each process's report as a repr, one list per process."""
    kernels = "\n".join(_kernel_source(i) for i in range(_N_KERNELS))
    (tmp_path / "shared_kernels.py").write_text(_SHARED_MODULE.format(kernels=kernels))
    code = (
        "import multiprocessing as mp, sys\n"
        f"sys.path.insert(0, {str(tmp_path)!r})\n"
        "import shared_kernels\n"
        "from sims import jit\n"
        "if __name__ == '__main__':\n"
        "    ctx = mp.get_context('spawn')\n"
        "    share = jit.SharedCompile(ctx)\n"
        f"    for _ in range({lost}):\n"
        "        share.take()\n"
        f"    ready, out = ctx.Barrier({processes}), ctx.Queue()\n"
        f"    ps = [ctx.Process(target=shared_kernels.child, args=(share, ready, out, {stall}))\n"
        f"          for _ in range({processes})]\n"
        "    for p in ps:\n"
        "        p.start()\n"
        "    reports = [out.get(timeout=240) for _ in ps]\n"
        "    for p in ps:\n"
        "        p.join()\n"
        "    print(repr(reports))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env={
            **os.environ,
            "PYTHONPATH": str(REPO),
            "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
        },
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()[-1]


def _expected(i: int) -> float:
    if i == _N_KERNELS - 1:
        return sum(j * 3.0 + 1.0 for j in range(_SLOW_LINES))
    return sum((i + j) * 3.0 + 1.0 for j in range(i + 2))


def test_two_processes_share_the_compiling_and_both_load_every_kernel(tmp_path: Path) -> None:
    reports = ast.literal_eval(_shared_load(tmp_path, processes=2))
    names = [f"k{i}" for i in range(_N_KERNELS)]
    compiled_by = {name: 0 for name in names}
    for report in reports:
        assert sorted(r[0] for r in report) == names  # every kernel, in each process
        for name, misses, hits, bound, value in report:
            assert misses + hits == 1, name  # compiled here or loaded from the cache
            compiled_by[name] += misses
            assert bound, name  # the module's name is the compiled kernel itself
            assert value == _expected(int(name[1:])), name
        assert sum(r[1] for r in report) >= 1  # each process did part of the work
    assert compiled_by == {name: 1 for name in names}  # and no kernel was compiled twice


def test_a_process_compiles_what_a_lost_partner_took_once_it_has_waited(tmp_path: Path) -> None:
    # two numbers taken by a "process" that never compiles them: after the stall the
    # one real process compiles those kernels too, and every kernel is loaded
    (report,) = ast.literal_eval(_shared_load(tmp_path, processes=1, lost=2, stall=0.5))
    assert [r[0] for r in report] == [f"k{i}" for i in range(_N_KERNELS)]
    assert all(misses == 1 and hits == 0 for _, misses, hits, _, _ in report)
    assert all(value == _expected(int(name[1:])) for name, _, _, _, value in report)
