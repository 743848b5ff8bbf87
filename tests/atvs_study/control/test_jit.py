"""When the compiled kernels load (`sims.jit`): not for a command that never
plans, and before a trial's first control period for one that does.

Each check runs in a fresh interpreter, since this test process may have loaded numba
already; the kernels' results are held to their Python formulas by the tests of the
modules that define them (test_kinematics, test_planner, test_trajectory).
"""

from __future__ import annotations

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
