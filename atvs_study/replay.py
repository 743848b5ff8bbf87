"""Replay of recorded trials in rerun, and re-simulation from the logged inputs.

This is the only module of the project that imports rerun. It reads the files of one
trial folder (docs/data-layout.md) and builds a recording column by column
(``send_columns``, never row by row) on its own `rr.RecordingStream`::

    trial.json, samples.parquet, events.jsonl ──► TrialData
    sims.make(system).scene() (after reset with the trial's scenario and seed) ──► layout
    TrialData + Scene ──► static scene, per-step columns, text log, blueprint ──► .rrd / viewer

Entity paths (stable, prefixed; timeline ``t`` in simulated seconds):

    world/scene/regions/<name>, world/scene/obstacles/<name>, world/scene/workspace  boxes
    world/tip                     point per step
    world/grapple                 transform per step; world/grapple/body a box
    world/logs/log<i>             transform per step; world/logs/log<i>/shape a capsule
                                  along the log's body x axis
    world/trace/grapple           the grapple's whole travelled path (static line)
    world/path/planned            the first planned path; world/path/current the newest
    world/path/closest, world/path/carrot   tracker points (absent while NaN)
    world/guidance                guidance force as arrows at the tip (right stick x/y →
                                  world x/z, left stick y → world y: the boom-tip layout)
    operator/axes/<axis>, operator/buttons/<button>, operator/ref/<joint>,
    operator/guidance/<lx|ly|rx|ry>, operator/authority      time series
    automation/ref/<joint>, automation/disagreement          time series
    automation/state              text entry whenever the mode/task state changes
    control/ref/<joint>, control/u/<joint>, joints/q/<joint>, joints/qd/<joint>
    events                        events.jsonl as text entries (collisions, aborts, limit
                                  hits as warnings); events/replay notes of the replay itself

A session folder replays every trial, one recording per trial (recording id
``<study>/<participant>/<session>/<trial-dir>``, all under one application id so the
viewer lists them side by side): trials have their own clocks starting at zero and
their own scenes, so one timeline across trials would mislead. With ``--save`` a
session's recordings go into the folder given, one ``<trial-dir>.rrd`` each.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import rerun as rr
import rerun.blueprint as rrb

from atvs_study.data_layout import (
    EVENTS_FILE,
    PROTOCOL_COPY,
    SAMPLES_PARQUET,
    SESSION_FILE,
    TRIAL_FILE,
)
from atvs_study.errors import UserError
from atvs_study.operators.base import AXES, BUTTONS
from sims.base import Box, Scene, System

APP_ID = "atvs-replay"
TIMELINE = "t"
GRAPPLE_HALF_SIZE = (0.25, 0.25, 0.15)  # drawing only: the scene does not size the grapple
GUIDE_SCALE = 1.0  # metres of arrow per unit of normalised stick force
_WARN_KINDS = {"collision", "abort", "limit_hit", "pause"}


# --- reading a trial -------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class TrialData:
    """One trial folder read into memory."""

    dir: Path
    meta: Mapping[str, Any]  # trial.json
    samples: pd.DataFrame
    events: tuple[Mapping[str, Any], ...]

    @property
    def joints(self) -> tuple[str, ...]:
        """Joint names in recorded order, from the ``q_<joint>`` columns."""
        return tuple(c[2:] for c in self.samples.columns if c.startswith("q_"))

    @property
    def n_logs(self) -> int:
        n = 0
        while f"log{n}_x" in self.samples.columns:
            n += 1
        return n

    @property
    def recording_id(self) -> str:
        m = self.meta
        parts = [str(m.get(k, "")) for k in ("study", "participant", "session")]
        return "/".join([*(p for p in parts if p), self.dir.name])


def is_trial_dir(path: Path) -> bool:
    return (path / TRIAL_FILE).is_file()


def trial_dirs(path: str | Path) -> list[Path]:
    """The trial folders of ``path``: itself if it is a trial, its trials if a session."""
    p = Path(path)
    if not p.exists():
        raise UserError(str(p), "does not exist", "give a trial folder or a session folder")
    if not p.is_dir():
        raise UserError(str(p), "is not a folder", "give a trial folder or a session folder")
    if is_trial_dir(p):
        return [p]
    if (p / SESSION_FILE).is_file():
        trials = sorted(d for d in p.iterdir() if d.is_dir() and is_trial_dir(d))
        if not trials:
            raise UserError(str(p), "this session has no recorded trial yet", "run a trial first")
        return trials
    raise UserError(
        str(p),
        f"is neither a trial folder (no {TRIAL_FILE}) nor a session folder (no {SESSION_FILE})",
        "give participants/<study>/<participant>/<session>[/trial-NNN]",
    )


def load_trial(trial_dir: str | Path) -> TrialData:
    """Read trial.json, samples.parquet and events.jsonl; UserError names what is wrong."""
    d = Path(trial_dir)
    if not is_trial_dir(d):
        raise UserError(str(d), f"is not a trial folder (no {TRIAL_FILE})", "give a trial folder")
    try:
        meta = json.loads((d / TRIAL_FILE).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise UserError(str(d / TRIAL_FILE), f"cannot be read: {exc}", "") from None
    parquet = d / SAMPLES_PARQUET
    if not parquet.is_file():
        raise UserError(
            str(d),
            f"has no {SAMPLES_PARQUET}",
            "the trial did not finish; `atvs run --resume` recovers it",
        )
    try:
        samples = pd.read_parquet(parquet)
    except Exception as exc:  # pyarrow raises several types for a damaged file
        raise UserError(str(parquet), f"cannot be read: {exc}", "") from None
    missing = [c for c in ("t", "tip_x", "grapple_x") if c not in samples.columns]
    if missing:
        raise UserError(str(parquet), f"lacks the columns {', '.join(missing)}", "")
    events: list[Mapping[str, Any]] = []
    path = d / EVENTS_FILE
    if path.is_file():
        for line in path.read_text(encoding="utf-8").splitlines():
            line = line.strip()
            if not line:
                continue
            try:
                events.append(json.loads(line))
            except json.JSONDecodeError:
                continue  # a line torn by a crash; the rest are whole
    return TrialData(dir=d, meta=meta, samples=samples, events=tuple(events))


# --- the system a trial ran on -----------------------------------------------------------------


def _protocol_copy(trial_dir: Path) -> Path | None:
    """The session's ``protocol.toml`` for a trial folder or an ``attempt-<k>`` inside one."""
    for folder in (trial_dir.parent, trial_dir.parent.parent):
        if (folder / PROTOCOL_COPY).is_file():
            return folder / PROTOCOL_COPY
    return None


def _scenario_for(trial: TrialData, system: System) -> object | None:
    """The trial's scenario object, from the session's protocol copy.

    A trial without a scenario name, or with ``default`` and no protocol copy, ran on the
    system's default scenario. A named scenario needs the copy (its parameters are there).
    """
    name = trial.meta.get("scenario")
    protocol_file = _protocol_copy(trial.dir)
    if not name or (protocol_file is None and name == "default"):
        return system.scenario
    if protocol_file is None:
        raise UserError(
            str(trial.dir / TRIAL_FILE),
            f"names scenario {name!r} but no {PROTOCOL_COPY} was found in its session folder",
            "replay the trial inside its session folder, next to the protocol copy",
        )
    from atvs_study.protocol import check_against_system, load_protocol

    protocol = load_protocol(protocol_file)
    scenarios = check_against_system(protocol, system)
    if str(name) not in scenarios:
        raise UserError(
            str(trial.dir / TRIAL_FILE),
            f"scenario {name!r} is not in {protocol_file}",
            "the protocol copy does not belong to this trial",
        )
    return scenarios[str(name)]


def trial_system(trial: TrialData) -> tuple[System, object | None]:
    """The trial's system, built and reset with the trial's scenario and seed."""
    import sims

    name = str(trial.meta.get("system", ""))
    try:
        system = sims.make(name)
    except KeyError as exc:
        raise UserError(str(trial.dir / TRIAL_FILE), f"system: {exc}", "") from None
    scenario = _scenario_for(trial, system)
    system.reset(scenario=scenario, seed=int(trial.meta.get("seed", 0)))
    return system, scenario


def _scene_or_none(trial: TrialData) -> tuple[Scene | None, str]:
    try:
        system, _ = trial_system(trial)
        return system.scene(), ""
    except Exception as exc:  # drawing goes on without the static layout
        return None, f"no static scene: {type(exc).__name__}: {exc}"


# --- building the recording ------------------------------------------------------------------


def _col(df: pd.DataFrame, name: str) -> np.ndarray:
    return df[name].to_numpy(dtype=float, copy=True)


def _xyz(df: pd.DataFrame, prefix: str) -> np.ndarray:
    return np.column_stack([_col(df, f"{prefix}_{c}") for c in "xyz"])


def _xyzw(df: pd.DataFrame, prefix: str) -> np.ndarray:
    """Recorded (w, x, y, z) columns as rerun's (x, y, z, w)."""
    return np.column_stack([_col(df, f"{prefix}_q{c}") for c in "xyzw"])


def _has(df: pd.DataFrame, *names: str) -> bool:
    return all(n in df.columns for n in names)


def _box_columns(boxes: Sequence[Box]) -> dict[str, Box]:
    return {b.name: b for b in boxes}


def _log_static_scene(rec: rr.RecordingStream, scene: Scene, n_logs: int) -> None:
    for group, boxes in (("regions", scene.regions), ("obstacles", scene.obstacles)):
        for name, b in _box_columns(boxes).items():
            rec.log(
                f"world/scene/{group}/{name}",
                rr.Boxes3D(
                    centers=[b.center],
                    half_sizes=[b.half_size],
                    labels=[name],
                    colors=[(90, 160, 90) if group == "regions" else (200, 80, 60)],
                    fill_mode="solid" if group == "obstacles" else None,
                ),
                static=True,
            )
    ws = scene.workspace
    rec.log(
        "world/scene/workspace",
        rr.Boxes3D(centers=[ws.center], half_sizes=[ws.half_size], colors=[(120, 120, 120)]),
        static=True,
    )
    # a log's long axis is its body x axis; rerun's capsules run along z: turn z onto x
    to_x = rr.RotationAxisAngle(axis=(0.0, 1.0, 0.0), degrees=90.0)
    for i in range(n_logs):
        if i >= len(scene.log_length) or i >= len(scene.log_radius):
            continue
        length, radius = float(scene.log_length[i]), float(scene.log_radius[i])
        rec.log(
            f"world/logs/log{i}/shape",
            rr.Capsules3D(
                lengths=[length],
                radii=[radius],
                translations=[(-0.5 * length, 0.0, 0.0)],
                rotation_axis_angles=[to_x],
                colors=[(160, 110, 60)],
            ),
            static=True,
        )


def _send_points(
    rec: rr.RecordingStream, path: str, index: rr.TimeColumn, points: np.ndarray, color: tuple
) -> None:
    """One point per step; steps where the point is NaN get an empty list (nothing drawn)."""
    ok = np.all(np.isfinite(points), axis=1)
    rec.send_columns(
        path,
        indexes=[index],
        columns=rr.Points3D.columns(
            positions=points[ok],
            radii=np.full(int(ok.sum()), 0.06, dtype=np.float32),
            colors=np.tile(np.array(color, dtype=np.uint8), (int(ok.sum()), 1)),
        ).partition(ok.astype(int)),
    )


def _send_scalars(rec: rr.RecordingStream, path: str, index: rr.TimeColumn, values: Any) -> None:
    rec.send_columns(
        path,
        indexes=[index],
        columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
    )


def _send_world(rec: rr.RecordingStream, df: pd.DataFrame, index: rr.TimeColumn, n: int) -> None:
    tip = _xyz(df, "tip")
    _send_points(rec, "world/tip", index, tip, (240, 200, 40))
    grapple = _xyz(df, "grapple")
    quat = (
        _xyzw(df, "grapple")
        if _has(df, "grapple_qw", "grapple_qx", "grapple_qy", "grapple_qz")
        else np.tile([0.0, 0.0, 0.0, 1.0], (len(df), 1))
    )
    rec.send_columns(
        "world/grapple",
        indexes=[index],
        columns=rr.Transform3D.columns(translation=grapple, quaternion=quat),
    )
    for i in range(n):
        p = f"log{i}"
        if not _has(df, f"{p}_x", f"{p}_qw"):
            continue
        rec.send_columns(
            f"world/logs/{p}",
            indexes=[index],
            columns=rr.Transform3D.columns(translation=_xyz(df, p), quaternion=_xyzw(df, p)),
        )
    for name, color in (("closest", (220, 40, 40)), ("carrot", (40, 90, 230))):
        if _has(df, f"{name}_x", f"{name}_y", f"{name}_z"):
            _send_points(rec, f"world/path/{name}", index, _xyz(df, name), color)
    if _has(df, "guide_lx", "guide_ly", "guide_rx", "guide_ry"):
        vec = GUIDE_SCALE * np.column_stack(
            [_col(df, "guide_rx"), _col(df, "guide_ly"), _col(df, "guide_ry")]
        )
        vec = np.nan_to_num(vec)
        rec.send_columns(
            "world/guidance",
            indexes=[index],
            columns=rr.Arrows3D.columns(origins=np.nan_to_num(tip), vectors=vec),
        )
    finite = grapple[np.all(np.isfinite(grapple), axis=1)]
    if len(finite) > 1:
        rec.log(
            "world/trace/grapple",
            rr.LineStrips3D([finite], colors=[(120, 120, 220)], radii=[0.015]),
            static=True,
        )


def _send_series(
    rec: rr.RecordingStream, df: pd.DataFrame, index: rr.TimeColumn, joints: Sequence[str]
) -> None:
    for a in AXES:
        if f"ax_{a}" in df.columns:
            _send_scalars(rec, f"operator/axes/{a}", index, _col(df, f"ax_{a}"))
    for b in BUTTONS:
        if f"btn_{b}" in df.columns:
            _send_scalars(rec, f"operator/buttons/{b}", index, df[f"btn_{b}"].astype(float))
    for prefix, path in (
        ("ref_op_", "operator/ref"),
        ("ref_auto_", "automation/ref"),
        ("ref_", "control/ref"),
        ("u_", "control/u"),
        ("q_", "joints/q"),
        ("qd_", "joints/qd"),
    ):
        for j in joints:
            if f"{prefix}{j}" in df.columns:
                _send_scalars(rec, f"{path}/{j}", index, _col(df, f"{prefix}{j}"))
    for c in ("lx", "ly", "rx", "ry"):
        if f"guide_{c}" in df.columns:
            _send_scalars(rec, f"operator/guidance/{c}", index, _col(df, f"guide_{c}"))
    if "authority" in df.columns:
        _send_scalars(rec, "operator/authority", index, _col(df, "authority"))
    if "disagreement" in df.columns:
        _send_scalars(rec, "automation/disagreement", index, _col(df, "disagreement"))
    if "state" in df.columns:
        state = df["state"].astype(str).to_numpy()
        t = _col(df, "t")
        changed = np.ones(len(state), dtype=bool)
        changed[1:] = state[1:] != state[:-1]
        if changed.any():
            rec.send_columns(
                "automation/state",
                indexes=[rr.TimeColumn(TIMELINE, duration=t[changed])],
                columns=rr.TextLog.columns(
                    text=[f"state: {s}" for s in state[changed]],
                    level=["DEBUG"] * int(changed.sum()),
                ),
            )


def _event_text(e: Mapping[str, Any]) -> str:
    text = str(e.get("kind", "?"))
    detail = e.get("detail")
    if detail and e.get("kind") != "path":
        text += f" {detail}"
    value = e.get("value")
    if isinstance(value, int | float) and math.isfinite(value):
        text += f" ({value:g})"
    return text


def _send_events(rec: rr.RecordingStream, events: Sequence[Mapping[str, Any]]) -> None:
    timed = [e for e in events if isinstance(e.get("t"), int | float)]
    if timed:
        rec.send_columns(
            "events",
            indexes=[rr.TimeColumn(TIMELINE, duration=[float(e["t"]) for e in timed])],
            columns=rr.TextLog.columns(
                text=[_event_text(e) for e in timed],
                level=["WARN" if e.get("kind") in _WARN_KINDS else "INFO" for e in timed],
            ),
        )
    paths: list[tuple[float, np.ndarray]] = []
    for e in timed:
        if e.get("kind") != "path":
            continue
        try:
            pts = np.asarray(json.loads(e.get("detail", "[]")), dtype=float).reshape(-1, 3)
        except (ValueError, TypeError):
            continue
        paths.append((float(e["t"]), pts))
    if paths:
        t0, first = paths[0]
        rec.send_columns(
            "world/path/planned",
            indexes=[rr.TimeColumn(TIMELINE, duration=[t0])],
            columns=rr.LineStrips3D.columns(strips=[first], colors=[(200, 60, 60)]),
        )
        rec.send_columns(
            "world/path/current",
            indexes=[rr.TimeColumn(TIMELINE, duration=[t for t, _ in paths])],
            columns=rr.LineStrips3D.columns(
                strips=[p for _, p in paths], colors=[(240, 140, 40)] * len(paths)
            ),
        )


def blueprint() -> rrb.Blueprint:
    """3D scene on the left; sticks, references, authority and the event log on the right."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="scene", origin="/world"),
            rrb.Vertical(
                rrb.TimeSeriesView(name="sticks", origin="/operator/axes"),
                rrb.TimeSeriesView(
                    name="references (operator / automation)",
                    contents=["/operator/ref/**", "/automation/ref/**"],
                ),
                rrb.TimeSeriesView(
                    name="authority and disagreement",
                    contents=["/operator/authority", "/automation/disagreement"],
                ),
                rrb.TextLogView(name="events", contents=["/events/**", "/automation/state"]),
                row_shares=[2, 2, 1, 2],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def build_recording(
    trial_dir: str | Path,
    *,
    save: Path | None,
    spawn: bool = False,
    scene: Scene | None = None,
) -> rr.RecordingStream:
    """A rerun recording of one trial (module docstring), on its own stream.

    ``save``: write a complete ``.rrd`` file there (done when this returns). ``spawn``:
    open a viewer and stream to it. ``scene``: the static layout; by default the trial's
    system is built with its scenario and seed to read it (without one the recording
    has no static boxes and says why in the event log).
    """
    trial = load_trial(trial_dir)
    note = ""
    if scene is None:
        scene, note = _scene_or_none(trial)
    rec = rr.RecordingStream(APP_ID, recording_id=trial.recording_id)
    if save is not None:
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        rec.save(str(save), default_blueprint=blueprint())
    elif spawn:
        rec.spawn(default_blueprint=blueprint())
    df = trial.samples
    index = rr.TimeColumn(TIMELINE, duration=_col(df, "t"))
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    if scene is not None:
        _log_static_scene(rec, scene, trial.n_logs)
    rec.log(
        "world/grapple/body",
        rr.Boxes3D(half_sizes=[GRAPPLE_HALF_SIZE], colors=[(90, 90, 90)]),
        static=True,
    )
    _send_world(rec, df, index, trial.n_logs)
    _send_series(rec, df, index, trial.joints)
    if note:
        rec.log("events/replay", rr.TextLog(note, level="WARN"), static=True)
    _send_events(rec, trial.events)
    rec.flush()
    if save is not None:
        rec.disconnect()  # closes the file sink: the .rrd is complete on disk
    return rec


# --- re-simulation ---------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class ResimReport:
    """The largest absolute difference between re-simulated and logged state, per group."""

    trial: Path
    steps: int
    # group → max |Δ| over its columns and all steps (``RESIM_GROUPS``; inf where one side
    # is NaN and the other not)
    max_diff: Mapping[str, float]
    worst: Mapping[str, str]  # group → the column where it occurs

    @property
    def identical(self) -> bool:
        return all(v == 0.0 for v in self.max_diff.values())

    def line(self) -> str:
        parts = [
            f"{k} {v:.3g} ({self.worst[k]})" if v else f"{k} 0" for k, v in self.max_diff.items()
        ]
        verdict = "bit-identical" if self.identical else "max |Δ|: " + ", ".join(parts)
        return f"{self.trial}: re-simulated {self.steps} steps — {verdict}"


RESIM_GROUPS = ("q", "qd", "tip", "grapple", "logs", "ref", "u")


def _resim_columns(joints: Sequence[str], steps: Sequence[Any]) -> dict[str, dict[str, Any]]:
    """The re-simulated values of each group of ``RESIM_GROUPS``, by samples column."""
    obs = [s.obs for s in steps]

    def stack(values: Sequence[Any], width: int) -> np.ndarray:
        return np.asarray(values, dtype=float).reshape(len(steps), width)

    q, qd = stack([o.q for o in obs], len(joints)), stack([o.qd for o in obs], len(joints))
    ref = stack([s.cmd.qd_ref for s in steps], len(joints))
    u = stack([s.u for s in steps], len(joints))
    tip = stack([o.tip for o in obs], 3)
    grapple = np.column_stack(
        [
            stack([o.grapple_pos for o in obs], 3),
            stack([o.grapple_quat for o in obs], 4),
            [o.claw_opening for o in obs],
        ]
    )
    grapple_cols = [*(f"grapple_{c}" for c in "xyz"), "grapple_qw", "grapple_qx"]
    grapple_cols += ["grapple_qy", "grapple_qz", "claw_opening"]
    logs: dict[str, np.ndarray] = {}
    n_logs = int(np.asarray(obs[0].log_pos).reshape(-1, 3).shape[0]) if obs else 0
    for i in range(n_logs):
        pos = stack([np.asarray(o.log_pos).reshape(-1, 3)[i] for o in obs], 3)
        quat = stack([np.asarray(o.log_quat).reshape(-1, 4)[i] for o in obs], 4)
        for k, c in enumerate(("x", "y", "z", "qw", "qx", "qy", "qz")):
            logs[f"log{i}_{c}"] = pos[:, k] if k < 3 else quat[:, k - 3]
    return {
        "q": {f"q_{j}": q[:, i] for i, j in enumerate(joints)},
        "qd": {f"qd_{j}": qd[:, i] for i, j in enumerate(joints)},
        "tip": {f"tip_{c}": tip[:, k] for k, c in enumerate("xyz")},
        "grapple": {c: grapple[:, k] for k, c in enumerate(grapple_cols)},
        "logs": logs,
        "ref": {f"ref_{j}": ref[:, i] for i, j in enumerate(joints)},
        "u": {f"u_{j}": u[:, i] for i, j in enumerate(joints)},
    }


def _max_abs_diff(a: np.ndarray, b: np.ndarray) -> float:
    """max |a − b|; equal where both are NaN, inf where only one is."""
    if a.shape != b.shape:
        return math.inf
    nan_a, nan_b = np.isnan(a), np.isnan(b)
    if np.any(nan_a != nan_b):
        return math.inf
    ok = ~nan_a
    return float(np.max(np.abs(a[ok] - b[ok]))) if ok.any() else 0.0


def resimulate(trial_dir: str | Path) -> ResimReport:
    """Feed the logged operator input back through the same system, mode, scenario and seed.

    Builds the system (reset with the trial's scenario and seed), the mode's arbiter
    (`atvs_study.modes.make_arbiter` with the logged mode parameters and goal) and the
    fixed-step loop at the logged rates, runs one step per logged row with a
    `ReplayOperator`, and compares with the log what the simulation and the controllers
    produced (``RESIM_GROUPS``): joint positions and speeds, the tip, the grapple and
    claw, the logs' poses, the references the PIDs tracked and their outputs.
    """
    from atvs_study.goal import TaskGoal
    from atvs_study.loop import Loop, LoopConfig, StepRecord
    from atvs_study.operators.replay_operator import ReplayOperator

    trial = load_trial(trial_dir)
    where = str(trial.dir / TRIAL_FILE)
    meta = trial.meta
    try:
        from atvs_study.modes import make_arbiter
    except ImportError as exc:
        raise UserError(
            where, f"cannot re-simulate: {exc}", "the modes package is needed"
        ) from None
    goal_d = meta.get("goal")
    if not isinstance(goal_d, Mapping):
        raise UserError(where, "has no goal", "re-simulation needs a trial recorded by the runner")
    goal = TaskGoal(
        source=str(goal_d["source"]), target=str(goal_d["target"]), logs=int(goal_d["logs"])
    )
    system, _ = trial_system(trial)
    seed = int(meta.get("seed", 0))
    arbiter = make_arbiter(
        system, str(meta.get("mode", "")), dict(meta.get("mode_params", {})), goal=goal, seed=seed
    )
    rates = {k: float(meta[k]) for k in ("control_rate", "physics_rate") if meta.get(k) is not None}
    config = LoopConfig(**rates) if rates else None
    df = trial.samples
    operator = ReplayOperator(df)
    steps: list[StepRecord] = []

    class _Keep:
        def record(self, step: StepRecord) -> None:
            steps.append(step)

    loop = Loop(system, operator, arbiter, config=config, recorder=_Keep())
    for _ in range(len(df)):
        loop.step()
    got = _resim_columns(system.spec.joint_names, steps)
    max_diff: dict[str, float] = {}
    worst: dict[str, str] = {}
    for group, cols in got.items():
        best, where_col = 0.0, ""
        for col, values in cols.items():
            if col not in df.columns:
                continue
            d = _max_abs_diff(values, _col(df, col))
            if d > best or not where_col:
                best, where_col = d, col
        if where_col:
            max_diff[group], worst[group] = best, where_col
    return ResimReport(trial=trial.dir, steps=len(steps), max_diff=max_diff, worst=worst)


# --- command line ----------------------------------------------------------------------------


def _save_targets(trials: Sequence[Path], save: str | None, session: bool) -> list[Path | None]:
    if save is None:
        return [None] * len(trials)
    target = Path(save)
    if not session:
        if target.suffix != ".rrd":
            raise UserError(
                f"--save {save}", "a trial recording is one .rrd file", "e.g. trial.rrd"
            )
        return [target]
    if target.suffix == ".rrd":
        raise UserError(
            f"--save {save}",
            "a session has one recording per trial",
            "give a folder; each trial is written as <trial-dir>.rrd in it",
        )
    if target.exists() and not target.is_dir():
        raise UserError(f"--save {save}", "is not a folder", "give a folder for the session")
    return [target / f"{t.name}.rrd" for t in trials]


def cli_replay(args: argparse.Namespace) -> int:
    """``atvs replay TRIAL_OR_SESSION [--save FILE.rrd | DIR] [--resimulate]``."""
    path = Path(args.trial)
    trials = trial_dirs(path)
    session = not is_trial_dir(path)
    status = 0
    if getattr(args, "resimulate", False):
        for t in trials:
            report = resimulate(t)
            print(report.line())
            status = max(status, 0 if report.identical else 1)
        if args.save is None:
            return status
    for t, target in zip(trials, _save_targets(trials, args.save, session), strict=True):
        build_recording(t, save=target, spawn=target is None)
        if target is not None:
            print(f"{t}: wrote {target}")
    return status
