"""Measuring another checkout side by side in the same run: a child interpreter with that
tree first on the import path, the trees taking turns, and the CPU time a run used.

Shared by the dry-run section's ``--baseline`` and ``benchmarks/modes_speed.py``; only
the parent uses it (an older tree, in the child, need not have it)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

THIS_TREE = Path(__file__).resolve().parents[2]


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and of its children that have ended.

    The CPU time a run cost, whichever processes ran it (a pool's workers, a Dask
    cluster's): on a shared host the wall clock also counts waiting for a core."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def run_in_tree(root: Path, args: Sequence[str]) -> Any:
    """``python ARGS`` with ``root`` first on the import path and as the working folder;
    the JSON of its last line on stdout."""
    env = dict(os.environ, PYTHONPATH=str(root))
    res = subprocess.run(
        [sys.executable, *args], env=env, cwd=root, check=True, capture_output=True, text=True
    )
    return json.loads(res.stdout.strip().splitlines()[-1])


def alternating(trees: Sequence[str], repeat: int) -> Iterator[tuple[int, str]]:
    """(repetition, tree) in run order: every tree once per repetition, the order reversed
    on every other one, so neither tree always runs first (a host's load drifts, and the
    first run of a pair warms the disk cache for the second)."""
    for i in range(repeat):
        for tree in trees if i % 2 == 0 else reversed(trees):
            yield i, tree
