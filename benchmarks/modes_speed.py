"""Cost of the loop's ``tasks`` phase (`SharedControl.command`) per mode and system.

    .venv/bin/python benchmarks/modes_speed.py [--seconds 10] [--repeat 3]
        [--baseline DIR] [--profile SYSTEM:MODE] [--clock wall|cpu]

For each system and mode (the pilot protocol's condition, as ``atvs bench`` runs it):
one untimed closed-loop run with the first simulated participant records the operator's
inputs; the timed runs then replay those inputs into a fresh trial (so every tree sees
the same stick movements) and report the wall time of ``arbiter.command`` per simulated
second and per control step, best of ``--repeat``.

``--baseline DIR`` measures another tree side by side in the same run (a checkout of an
older revision, e.g. ``git worktree add /tmp/old HEAD~1``): each repetition runs the
baseline and this tree one after the other in fresh processes, the order reversed on
every other repetition (`atvs_study.bench.trees`, shared with ``atvs bench
--baseline``), with the same recorded inputs, and the table shows both and the
speed-up. ``--profile SYSTEM:MODE`` prints the cProfile of ``command`` for one pair
instead (e.g. ``loader2d-v1:replanning``).
``--clock cpu`` times ``command`` with the thread's CPU time instead of the wall clock:
on a machine shared with other work (more runnable processes than cores) the wall clock
also counts the time the process waited for a core, which swamps the differences.
No test asserts a wall-clock threshold.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import tempfile
import time
from pathlib import Path

import numpy as np

SYSTEMS = ("loader2d-v1", "forwarder830-v1")
ROOT = Path(__file__).resolve().parent.parent


class _Recording:
    """Operator wrapper that keeps every input it hands out."""

    def __init__(self, inner: object) -> None:
        self.inner = inner
        self.axes: list[np.ndarray] = []
        self.buttons: list[np.ndarray] = []

    def act(self, view, guidance, t):
        inp = self.inner.act(view, guidance, t)
        self.axes.append(np.array(inp.axes, dtype=float))
        self.buttons.append(np.array(inp.buttons, dtype=bool))
        return inp


class _Replay:
    def __init__(self, axes: np.ndarray, buttons: np.ndarray) -> None:
        self.axes, self.buttons, self.i = axes, buttons, 0

    def act(self, view, guidance, t):
        from atvs_study.operators.base import OperatorInput

        i = min(self.i, len(self.axes) - 1)
        self.i += 1
        return OperatorInput(self.axes[i].copy(), self.buttons[i].copy())


CLOCKS = {"wall": time.perf_counter_ns, "cpu": time.thread_time_ns}


class _Timed:
    """Arbiter wrapper: total time spent in ``command`` (wall or thread CPU time)."""

    def __init__(self, inner: object, clock: str = "wall") -> None:
        self.inner = inner
        self.clock = CLOCKS[clock]
        self.ns = 0
        self.calls = 0

    def command(self, inp, obs, t):
        t0 = self.clock()
        cmd = self.inner.command(inp, obs, t)
        self.ns += self.clock() - t0
        self.calls += 1
        return cmd


def _trial(name: str, mode: str, seed: int):
    """(system, pilot, params, goal) for one pilot condition, the system reset."""
    import sims
    from atvs_study.bench.closed_loop import condition, load_pilot
    from atvs_study.bench.config import BenchConfig

    system = sims.make(name)
    pilot = load_pilot(system, BenchConfig())
    _, params = condition(pilot, mode)
    system.reset(scenario=pilot.scenario, seed=seed)
    return system, pilot, params, pilot.protocol.task.goal


def record_inputs(name: str, mode: str, seconds: float, seed: int) -> tuple[np.ndarray, ...]:
    from atvs_study.loop import Loop
    from atvs_study.modes import brief_for, make_arbiter
    from atvs_study.operators.population import draw_population

    system, pilot, params, goal = _trial(name, mode, seed)
    person = draw_population(1, seed)[0]
    op = _Recording(
        person.operator_for(system, goal=goal, brief=brief_for(system, mode, params), trial_index=1)
    )
    arbiter = make_arbiter(system, mode, params, goal=goal, seed=seed)
    Loop(system, op, arbiter, config=pilot.config).run(seconds)
    return np.array(op.axes), np.array(op.buttons)


def time_command(
    name: str,
    mode: str,
    axes: np.ndarray,
    buttons: np.ndarray,
    seed: int,
    profile: bool = False,
    clock: str = "wall",
) -> dict[str, float]:
    """Replay the inputs into a fresh trial; wall time of ``command`` per sim s and step."""
    from atvs_study.loop import Loop
    from atvs_study.modes import make_arbiter

    system, pilot, params, goal = _trial(name, mode, seed)
    arbiter = _Timed(make_arbiter(system, mode, params, goal=goal, seed=seed), clock)
    loop = Loop(system, _Replay(axes, buttons), arbiter, config=pilot.config)
    n = len(axes)
    if profile:
        prof = cProfile.Profile()
        inner = arbiter.inner
        arbiter.inner = _Profiled(inner, prof)
        for _ in range(n):
            loop.step()
        pstats.Stats(prof).sort_stats(os.environ.get("SORT", "tottime")).print_stats(
            int(os.environ.get("TOP", "25"))
        )
    else:
        for _ in range(n):
            loop.step()
    sim_s = n * pilot.config.period
    return {
        "ms_per_sim_s": arbiter.ns * 1e-6 / sim_s,
        "us_per_step": arbiter.ns * 1e-3 / max(arbiter.calls, 1),
    }


class _Profiled:
    def __init__(self, inner: object, prof: cProfile.Profile) -> None:
        self.inner, self.prof = inner, prof

    def command(self, inp, obs, t):
        self.prof.enable()
        try:
            return self.inner.command(inp, obs, t)
        finally:
            self.prof.disable()


def _child(inputs: Path, seed: int, clock: str) -> None:
    """Time every recorded (system, mode) once; JSON on stdout."""
    data = np.load(inputs)
    out: dict[str, dict[str, float]] = {}
    for key in sorted({k.rsplit("#", 1)[0] for k in data.files}):
        name, mode = key.split("|")
        axes, buttons = data[f"{key}#axes"], data[f"{key}#buttons"]
        out[key] = time_command(name, mode, axes, buttons, seed, clock=clock)
    print(json.dumps(out))


def _run_tree(root: Path, inputs: Path, seed: int, clock: str) -> dict[str, dict[str, float]]:
    from atvs_study.bench.trees import run_in_tree

    return run_in_tree(
        root, [__file__, "--child", str(inputs), "--seed", str(seed), "--clock", clock]
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated s per mode")
    ap.add_argument("--repeat", type=int, default=3, help="best of N")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--baseline", type=Path, help="another tree to measure side by side")
    ap.add_argument("--profile", help="SYSTEM:MODE — print cProfile of command instead")
    ap.add_argument(
        "--clock", choices=tuple(CLOCKS), default="wall", help="wall or thread CPU time"
    )
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        _child(args.child, args.seed, args.clock)
        return
    from atvs_study.bench.trees import alternating  # here: a --child may run an older tree
    from atvs_study.modes import mode_names

    if args.profile:
        name, mode = args.profile.split(":")
        axes, buttons = record_inputs(name, mode, args.seconds, args.seed)
        time_command(name, mode, axes, buttons, args.seed, profile=True)
        return
    with tempfile.TemporaryDirectory() as tmp:
        inputs = Path(tmp) / "inputs.npz"
        arrays: dict[str, np.ndarray] = {}
        for name in SYSTEMS:
            for mode in mode_names():
                axes, buttons = record_inputs(name, mode, args.seconds, args.seed)
                arrays[f"{name}|{mode}#axes"], arrays[f"{name}|{mode}#buttons"] = axes, buttons
        np.savez(inputs, **arrays)
        trees = {"this": ROOT} if args.baseline is None else {"base": args.baseline, "this": ROOT}
        best: dict[str, dict[str, dict[str, float]]] = {t: {} for t in trees}
        for _, tree in alternating(tuple(trees), args.repeat):
            for key, r in _run_tree(trees[tree], inputs, args.seed, args.clock).items():
                old = best[tree].get(key)
                if old is None or r["ms_per_sim_s"] < old["ms_per_sim_s"]:
                    best[tree][key] = r
    print(
        f"tasks phase (SharedControl.command), best of {args.repeat}, {args.seconds:g} sim s, "
        f"{args.clock} clock"
    )
    head = f"{'system':16s} {'mode':11s}"
    for tree in trees:
        head += f" {tree + ' ms/sim s':>15s} {'µs/step':>8s}"
    print(head + ("   speed-up" if len(trees) == 2 else ""))
    for key in best["this"]:
        name, mode = key.split("|")
        line = f"{name:16s} {mode:11s}"
        for tree in trees:
            r = best[tree][key]
            line += f" {r['ms_per_sim_s']:15.2f} {r['us_per_step']:8.1f}"
        if len(trees) == 2:
            line += (
                f" {best['base'][key]['ms_per_sim_s'] / best['this'][key]['ms_per_sim_s']:9.2f}×"
            )
        print(line)


if __name__ == "__main__":
    main()
