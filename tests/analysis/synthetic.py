"""Write a small synthetic study in the layout of docs/data-layout.md (schema 1).

The recorder is built elsewhere; these files follow the document, not its code. Each
trial moves the tip along a straight planned path with a minimum-jerk profile, so its
metrics are known: the duration depends on the mode (that is the effect the statistics
must find), the tip leaves the path sideways by a known sine bump, and the stick,
authority and event columns carry mode-dependent values.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from analysis.integrity import CHECKSUM_KEY, samples_sha256

MODES = ("manual", "blending", "trajectory")
# Mean completion time per mode (s); the fixture's "true" mode effect.
MODE_TIME = {"manual": 14.0, "blending": 11.0, "trajectory": 8.0}
MODE_AUTHORITY = {"manual": 1.0, "blending": 0.5, "trajectory": 0.2}
RATE = 20.0  # samples per second
START = np.array([0.0, 0.0, 2.0])  # x along, z up, y = 0 (the planar loader lives in x–z)
GOAL = np.array([4.0, 0.0, 2.0])
BUMP = 0.1  # m, peak sideways departure from the planned path
HANG = 1.5  # m, grapple below the tip


@dataclass(frozen=True)
class Damage:
    """Which defects to plant (see ``write_study``).

    The first four are gaps a crash or an experimenter leaves, in participant P01's
    session; analysis keeps those trials' rows and notes them. The others damage files
    after they were written, each in its own trial of another participant (`SPOTS`):
    analysis must list each as one problem and leave the trial (or, for a manifest, the
    session) out of every number.
    """

    no_trial_json: bool = False
    stream_only: bool = False
    aborted_without_samples: bool = False
    not_run: bool = False
    truncated_parquet: bool = False
    garbage_parquet: bool = False
    garbage_stream: bool = False
    binary_event_line: bool = False
    non_object_event_line: bool = False
    binary_trial_json: bool = False
    non_object_trial_json: bool = False
    unknown_outcome: bool = False
    missing_t_column: bool = False
    duplicated_rows: bool = False
    flipped_bytes: bool = False
    foreign_trial_json: bool = False
    tlx_wrong_types: bool = False
    malformed_manifest: bool = False
    backup_copy: bool = False

    @classmethod
    def every_file_damage(cls) -> Damage:
        return cls(**{name: True for name in SPOTS})


# Where each file damage is planted: (participant, trial index); a trial index of 0 means
# the session as a whole. Each trial is a measured one (index 1 is the practice trial).
SPOTS: dict[str, tuple[str, int]] = {
    "truncated_parquet": ("P02", 2),
    "garbage_parquet": ("P02", 3),
    "garbage_stream": ("P02", 4),
    "binary_event_line": ("P02", 5),
    "non_object_event_line": ("P02", 6),
    "binary_trial_json": ("P03", 2),
    "non_object_trial_json": ("P03", 3),
    "unknown_outcome": ("P03", 4),
    "missing_t_column": ("P03", 5),
    "duplicated_rows": ("P04", 2),
    "flipped_bytes": ("P04", 3),
    "foreign_trial_json": ("P04", 4),
    "tlx_wrong_types": ("P04", 0),
    "malformed_manifest": ("P06", 0),
    "backup_copy": ("P05", 0),
}


def min_jerk(tau: np.ndarray) -> np.ndarray:
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def trial_samples(duration: float, authority: float, swing_deg: float) -> pd.DataFrame:
    """Samples of one trial: tip from START to GOAL in ``duration`` s, sideways bump."""
    t = np.arange(0.0, duration + 1e-9, 1.0 / RATE)
    tau = t / duration
    s = min_jerk(tau)
    tip = START + np.outer(s, GOAL - START)
    # The planar loader moves in x (along) and z (up); y stays 0. The tip arcs up off
    # the straight planned path by BUMP at mid-trial.
    tip[:, 2] += BUMP * np.sin(np.pi * tau)
    # The grapple hangs below the tip, swinging in x by a fixed angle at mid-trial.
    angle = np.radians(swing_deg) * np.sin(np.pi * tau)
    grapple = tip + np.column_stack([HANG * np.sin(angle), 0 * t, -HANG * np.cos(angle)])
    speed = np.gradient(s, t)
    n = len(t)
    data = {
        "step": np.arange(n),
        "t": t,
        "ax_left_x": speed / speed.max(),
        "ax_left_y": np.zeros(n),
        "ax_left_twist": np.zeros(n),
        "ax_right_x": np.zeros(n),
        "ax_right_y": np.zeros(n),
        "ax_right_twist": np.zeros(n),
        "btn_start": np.zeros(n, dtype=bool),
        "q_trolley": tip[:, 0],
        "qd_trolley": np.gradient(tip[:, 0], t),
        "tip_x": tip[:, 0],
        "tip_y": tip[:, 1],
        "tip_z": tip[:, 2],
        "grapple_x": grapple[:, 0],
        "grapple_y": grapple[:, 1],
        "grapple_z": grapple[:, 2],
        "held": np.ones(n, dtype=np.int64),
        "authority": np.full(n, authority),
        "disagreement": np.zeros(n),
        "state": np.array(["move"] * n),
    }
    return pd.DataFrame(data)


def trial_events(duration: float, n_collisions: int, takeovers: int) -> list[dict]:
    path = [START.tolist(), GOAL.tolist()]
    ev = [
        {"t": 0.0, "kind": "trial_start", "detail": None, "value": None},
        {"t": 0.0, "kind": "path", "detail": json.dumps(path), "value": None},
        {"t": 0.5, "kind": "grasp", "detail": "log0", "value": None},
    ]
    for k in range(n_collisions):
        ev.append(
            {"t": 1.0 + k, "kind": "collision", "detail": "log0|pole", "value": 5.0 * (k + 1)}
        )
    for k in range(takeovers):
        ev.append({"t": 2.0 + k, "kind": "takeover", "detail": None, "value": 0.5})
    ev += [
        {"t": duration, "kind": "delivered", "detail": "log0", "value": None},
        {"t": duration, "kind": "trial_end", "detail": "success", "value": None},
    ]
    return [{"schema": 1, **e} for e in ev]


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=1), encoding="utf-8")


def write_study(
    root: Path,
    *,
    study: str = "pilot-loader",
    n_participants: int = 6,
    reps: int = 2,
    seed: int = 7,
    damage: Damage = Damage(),
) -> Path:
    """Write ``root/<study>/P01..Pnn/s1/`` with a Latin-square (rotation) mode order.

    Each participant does one practice trial in their first mode, then ``reps`` trials
    per mode in their order. Returns the study folder.
    """
    rng = np.random.default_rng(seed)
    study_dir = root / study
    for p in range(n_participants):
        pid = f"P{p + 1:02d}"
        sdir = study_dir / pid / "s1"
        sdir.mkdir(parents=True)
        order = [MODES[(p + k) % len(MODES)] for k in range(len(MODES))]
        plan = [("practice", order[0], 1, 1)]
        plan += [
            (mode, mode, pos + 1, r + 1) for pos, mode in enumerate(order) for r in range(reps)
        ]
        speed = rng.normal(1.0, 0.05)  # participant's own pace
        trials, done = [], {}
        for i, (kind, mode, pos, rep) in enumerate(plan, start=1):
            practice = kind == "practice"
            entry = {
                "index": i,
                "dir": f"trial-{i:03d}",
                "condition": mode,
                "mode": mode,
                "block": 0 if practice else pos,
                "order_position": pos,
                "practice": practice,
                "repetition": rep,
                "scenario": "default",
                "seed": int(rng.integers(1 << 30)),
            }
            trials.append(entry)
            duration = round(MODE_TIME[mode] * speed + rng.normal(0, 0.3), 2)
            outcome = "success"
            tdir = sdir / entry["dir"]
            if damage.not_run and pid == "P01" and i == len(plan):
                continue  # planned, never run
            tdir.mkdir()
            aborted = damage.aborted_without_samples and pid == "P01" and i == 3
            if aborted:
                outcome = "aborted"
            done[str(i)] = outcome
            info = {
                "schema": 1,
                "study": study,
                "participant": pid,
                "session": "s1",
                **{k: v for k, v in entry.items() if k != "dir"},
                "system": "loader2d-v1",
                "operator": "simulated:novice",
                "protocol_sha256": "0" * 64,
                "versions": {"atvs_study": "0.1.0"},
                "outcome": outcome,
                "duration": duration,
                "time_limit": 60.0,
                "metrics": {"completion_time": duration},
            }
            samples = trial_samples(duration, MODE_AUTHORITY[mode], swing_deg=2.0 * (pos))
            if not aborted:
                info["samples"] = len(samples)  # as the recorder states it at trial end
            if not (damage.no_trial_json and pid == "P01" and i == 2):
                _write_json(tdir / "trial.json", info)
            events = trial_events(duration, n_collisions=pos - 1, takeovers=order.index(mode))
            if aborted:
                events = [
                    *events[:3],
                    {
                        "schema": 1,
                        "t": 1.0,
                        "kind": "abort",
                        "detail": "operator stop",
                        "value": None,
                    },
                ]
            (tdir / "events.jsonl").write_text(
                "".join(json.dumps(e) + "\n" for e in events), encoding="utf-8"
            )
            if aborted:
                continue
            if damage.stream_only and pid == "P01" and i == 4:
                _write_stream(tdir / "samples.arrows", samples)
            else:
                write_parquet(tdir / "samples.parquet", samples)
        _write_json(
            sdir / "session.json",
            {
                "schema": 1,
                "study": study,
                "participant": pid,
                "session": "s1",
                "protocol_file": f"protocols/{study}.toml",
                "protocol_sha256": "0" * 64,
                "system": "loader2d-v1",
                "seed": seed,
                "counterbalance": "latin",
                "condition_order": order,
                "trials": trials,
                "done": done,
            },
        )
        for pos, mode in enumerate(order, start=1):
            scales = {
                "mental": 60 - 10 * MODES.index(mode),
                "physical": 30,
                "temporal": 40,
                "performance": 30,
                "effort": 50 - 5 * MODES.index(mode) + p,
                "frustration": 20,
            }
            _write_json(
                sdir / f"tlx-{pos}.json",
                {
                    "schema": 1,
                    "block": pos,
                    "condition": mode,
                    "order_position": pos,
                    "scales": scales,
                    "raw_tlx": round(sum(scales.values()) / 6, 2),
                },
            )
    _plant(study_dir, damage)
    return study_dir


def write_parquet(path: Path, samples: pd.DataFrame, **options: object) -> None:
    """Samples as the recorder writes them: the checksum in the key-value metadata."""
    table = pa.Table.from_pandas(samples, preserve_index=False)
    meta = {"schema": "1", CHECKSUM_KEY: samples_sha256(table)}
    pq.write_table(table.replace_schema_metadata(meta), path, **options)


def _plant(study_dir: Path, damage: Damage) -> None:
    """Damage the written files as ``damage`` says, at `SPOTS`."""
    for name in (f.name for f in fields(damage)):
        if name in SPOTS and getattr(damage, name):
            pid, index = SPOTS[name]
            sdir = study_dir / pid / "s1"
            _DAMAGES[name](sdir, sdir / f"trial-{index:03d}")


def _truncated_parquet(sdir: Path, tdir: Path) -> None:
    path = tdir / "samples.parquet"
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _garbage_parquet(sdir: Path, tdir: Path) -> None:
    data = np.random.default_rng(1).integers(0, 256, 4000, dtype=np.uint8).tobytes()
    (tdir / "samples.parquet").write_bytes(b"PAR1" + data + b"PAR1")


def _garbage_stream(sdir: Path, tdir: Path) -> None:
    (tdir / "samples.parquet").unlink()
    (tdir / "samples.arrows").write_bytes(b"\xff\xff\xff\xff" + bytes(range(256)) * 8)


def _insert_event_line(tdir: Path, line: bytes) -> None:
    path = tdir / "events.jsonl"
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join([*lines[:2], line + b"\n", *lines[2:]]))


def _binary_event_line(sdir: Path, tdir: Path) -> None:
    _insert_event_line(tdir, b"\x00\x9f\xfe binary \xc3\x28")


def _non_object_event_line(sdir: Path, tdir: Path) -> None:
    _insert_event_line(tdir, b'[1, "collision", 5.0]')


def _binary_trial_json(sdir: Path, tdir: Path) -> None:
    (tdir / "trial.json").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\xff")


def _non_object_trial_json(sdir: Path, tdir: Path) -> None:
    (tdir / "trial.json").write_text('["success", 12.5]', encoding="utf-8")


def _edit_json(path: Path, **changes: object) -> None:
    data = json.loads(path.read_text(encoding="utf-8"))
    data.update(changes)
    _write_json(path, data)


def _unknown_outcome(sdir: Path, tdir: Path) -> None:
    _edit_json(tdir / "trial.json", outcome="succeeded")


def _missing_t_column(sdir: Path, tdir: Path) -> None:
    path = tdir / "samples.parquet"
    write_parquet(path, pd.read_parquet(path).drop(columns=["t"]))


def _duplicated_rows(sdir: Path, tdir: Path) -> None:
    # 2.5 × the rows, rewritten as a careless tool would: a fresh (valid) checksum
    path = tdir / "samples.parquet"
    s = pd.read_parquet(path)
    write_parquet(path, pd.concat([s, s, s.iloc[: len(s) // 2]], ignore_index=True))


def _flipped_bytes(sdir: Path, tdir: Path) -> None:
    # Plain, uncompressed pages: a flipped byte inside tip_x's values decodes silently.
    path = tdir / "samples.parquet"
    write_parquet(path, pd.read_parquet(path), compression="none", use_dictionary=False)
    meta = pq.ParquetFile(path).metadata.row_group(0)
    column = next(
        meta.column(i) for i in range(meta.num_columns) if meta.column(i).path_in_schema == "tip_x"
    )
    data = bytearray(path.read_bytes())
    at = column.data_page_offset + column.total_compressed_size // 2
    data[at] ^= 0x40
    path.write_bytes(bytes(data))


def _foreign_trial_json(sdir: Path, tdir: Path) -> None:
    other = tdir.with_name(f"trial-{int(tdir.name[-3:]) + 1:03d}")
    shutil.copyfile(other / "trial.json", tdir / "trial.json")


def _tlx_wrong_types(sdir: Path, tdir: Path) -> None:
    path = sdir / "tlx-1.json"
    scales = json.loads(path.read_text(encoding="utf-8"))["scales"]
    _edit_json(path, scales={**scales, "mental": "high"})


def _malformed_manifest(sdir: Path, tdir: Path) -> None:
    path = sdir / "session.json"
    trials = json.loads(path.read_text(encoding="utf-8"))["trials"]
    _edit_json(path, trials=[{**trials[0], "index": "one"}, *trials[1:]])


def _backup_copy(sdir: Path, tdir: Path) -> None:
    shutil.copytree(sdir, sdir.parent / "s1-backup")


_DAMAGES = {
    "truncated_parquet": _truncated_parquet,
    "garbage_parquet": _garbage_parquet,
    "garbage_stream": _garbage_stream,
    "binary_event_line": _binary_event_line,
    "non_object_event_line": _non_object_event_line,
    "binary_trial_json": _binary_trial_json,
    "non_object_trial_json": _non_object_trial_json,
    "unknown_outcome": _unknown_outcome,
    "missing_t_column": _missing_t_column,
    "duplicated_rows": _duplicated_rows,
    "flipped_bytes": _flipped_bytes,
    "foreign_trial_json": _foreign_trial_json,
    "tlx_wrong_types": _tlx_wrong_types,
    "malformed_manifest": _malformed_manifest,
    "backup_copy": _backup_copy,
}


def _write_stream(path: Path, samples: pd.DataFrame) -> None:
    import pyarrow as pa
    import pyarrow.ipc

    table = pa.Table.from_pandas(samples, preserve_index=False)
    with pa.OSFile(str(path), "wb") as sink, pyarrow.ipc.new_stream(sink, table.schema) as w:
        for batch in table.to_batches(max_chunksize=50):
            w.write_batch(batch)
