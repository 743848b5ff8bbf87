"""DESIGN.md's one-way arrows, checked on the source and on what an import really loads.

* ``sims`` knows nothing of studies: it never imports ``atvs_study`` or ``analysis``;
* ``analysis`` reads files: it never imports the simulators, the runner or any other
  ``atvs_study`` module, except the data layout's names (`atvs_study.data_layout`),
  which import only the standard library and `atvs_study.errors`;
* the operators never import the modes (the modes hand them a `ModeBrief`).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# what analysis may import from atvs_study, and what that may import in turn
ANALYSIS_MAY_IMPORT = {"atvs_study.data_layout"}
DATA_LAYOUT_MAY_IMPORT = {"atvs_study.errors"}


def imports(package: str) -> list[tuple[str, str]]:
    """(file relative to the repository, imported module) for every import in ``package``
    (a folder or one file), absolute or relative, at any depth (lazy imports included)."""
    found = []
    where = ROOT / package
    for path in sorted(where.rglob("*.py")) if where.is_dir() else [where]:
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                found += [(str(path.relative_to(ROOT)), a.name) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                module = node.module or ""
                if node.level:  # relative: resolve against this module's package
                    base = name.split(".")[: -node.level]
                    module = ".".join([*base, module] if module else base)
                found.append((str(path.relative_to(ROOT)), module))
    return found


def top(module: str) -> str:
    return module.split(".")[0]


def test_imports_sees_lazy_and_relative_imports():
    # the checker itself: a lazy import inside a function is found, with its module
    found = imports("atvs_study/control")
    assert ("atvs_study/control/tip.py", "atvs_study.control.kinematics") in found


def test_sims_never_imports_the_study_or_the_analysis():
    offenders = [(f, m) for f, m in imports("sims") if top(m) in {"atvs_study", "analysis"}]
    assert offenders == []


def test_analysis_imports_no_simulator_or_runner_code():
    forbidden = {"sims", "mujoco", "pymunk", "pygame", "rerun"}
    offenders = [
        (f, m)
        for f, m in imports("analysis")
        if top(m) in forbidden or (top(m) == "atvs_study" and m not in ANALYSIS_MAY_IMPORT)
    ]
    assert offenders == []


def test_the_data_layout_analysis_imports_is_standard_library_only():
    stdlib = sys.stdlib_module_names
    assert imports("atvs_study/data_layout.py"), "the checker read the file"
    for f, m in imports("atvs_study/data_layout.py"):
        assert m == "__future__" or top(m) in stdlib or m in DATA_LAYOUT_MAY_IMPORT, (f, m)
    for f, m in imports("atvs_study/errors.py"):
        assert m == "__future__" or top(m) in stdlib, (f, m)


def test_operators_never_import_the_modes():
    offenders = [
        (f, m) for f, m in imports("atvs_study/operators") if m.startswith("atvs_study.modes")
    ]
    assert offenders == []


def loaded_by(package: str) -> set[str]:
    """Every module a fresh interpreter holds after importing all of ``package``'s modules:
    what an import really pulls in, transitively."""
    modules = sorted(
        ".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        for p in (ROOT / package).rglob("*.py")
        if p.name != "__main__.py"
    )
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "print('\\n'.join(sorted(sys.modules)))\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    return set(run.stdout.split())


def test_importing_analysis_loads_no_simulator_runner_or_study_code():
    study = {"atvs_study", *ANALYSIS_MAY_IMPORT, *DATA_LAYOUT_MAY_IMPORT}
    bad = sorted(
        m
        for m in loaded_by("analysis")
        if top(m) in {"sims", "mujoco", "pymunk", "pygame", "rerun"}
        or (top(m) == "atvs_study" and m not in study)
    )
    assert bad == []


def test_importing_sims_loads_no_study_or_analysis_code():
    bad = sorted(m for m in loaded_by("sims") if top(m) in {"atvs_study", "analysis"})
    assert bad == []


def test_the_names_analysis_repeats_are_the_writers():
    # analysis may not import the operator or the questionnaire that define them
    from analysis import layout
    from atvs_study.operators.base import AXES
    from atvs_study.questionnaire import TLX_SCALES

    assert layout.AXES == AXES
    assert layout.TLX_SCALES == TLX_SCALES
