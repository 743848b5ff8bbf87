"""Crash-safe recording of one trial: samples, events and atomically replaced JSON.

Data flow while a trial runs::

    Loop.step ──StepRecord──► Recorder.record      one row into preallocated buffers
                                  │ every control_rate rows (1 simulated s) or 1 wall s
                                  ▼
                              samples.arrows       Arrow IPC stream, one record batch
                                  │ at trial end, or on --resume after a crash
                                  ▼
                              samples.parquet      schema version in the key-value metadata

The stream goes through a buffer emptied into the file after every batch (one write
call a batch, not one a column buffer), so once `Recorder.flush` returns the batch is in
the operating system's hands: a killed process loses at most the rows since the last
flush (≤ 1 s). A batch torn by the kill is dropped when the stream is read
back; the batches before it are whole. ``events.jsonl`` is flushed line by line, and
JSON files are replaced atomically (temporary file, fsync, ``os.replace``).

`record` copies a step into one row of a float buffer (one concatenation of its arrays,
then its scalars) and its buttons into a row of a boolean one; it keeps nothing else but
the row's ``state`` string reference. The batch's Arrow columns are made once, each a
slice of one block per type; a flush fills the blocks in place, all in one compiled
pass (`_fill_blocks`), and writes the batch over them.
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from array import array
from collections.abc import Mapping, Sequence
from itertools import accumulate
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.ipc
import pyarrow.parquet as pq

from analysis.integrity import CHECKSUM_KEY, samples_sha256
from atvs_study.data_layout import LSL_TIME, SAMPLES_PARQUET, SAMPLES_STREAM, SCHEMA
from atvs_study.loop import StepRecord
from atvs_study.operators.base import AXES, BUTTONS
from sims import jit
from sims.base import JointKind, SystemSpec
from sims.jit import kernel

FLUSH_WALL_SECONDS = 1.0
ZSTD_LEVEL = 3  # samples.parquet (`write_samples_parquet`)
LOG_FIELDS = ("x", "y", "z", "qw", "qx", "qy", "qz")
RESOLUTION_KEY = "resolution"  # samples metadata: JSON {"2^-13": [column, …], …}

# The physical resolution samples are stored at (docs/data-layout.md, "Resolution"):
# powers of two, so a rounded value is exact in float32 and its low mantissa bits are 0.
LENGTH_QUANTUM = 2.0**-13  # m, 0.12 mm
ANGLE_QUANTUM = 2.0**-16  # rad, 15 µrad (0.15 mm at 10 m reach)
QUAT_QUANTUM = 2.0**-16  # orientation quaternion components
SPEED_QUANTUM = 2.0**-12  # rad/s or m/s, 0.24 mrad/s (speeds and velocity references)
SIGNAL_QUANTUM = 2.0**-14  # dimensionless 0..1 or −1..1: PID outputs, authority, opening, …
# the machine's own joints (steering, wheels; `JointRole.crane` False): it stands while
# the crane works, and these show whether it rolled or rocked — 1 mrad is 0.6 mm at the
# rim; their speeds, references and PID outputs are contact jitter around 0
MACHINE_QUANTUM = 2.0**-10  # rad
MACHINE_RATE_QUANTUM = 2.0**-6  # rad/s (1 cm/s at the rim), and of the full signal


def write_json_atomic(path: Path, data: Mapping[str, Any]) -> None:
    """Replace ``path`` with ``data`` so a reader sees the old file or the new, never half."""
    text = json.dumps(data, indent=1, allow_nan=False, default=_json_default) + "\n"
    write_bytes_atomic(Path(path), text.encode("utf-8"))


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Replace ``path`` with ``data``: a hidden temporary beside it, fsync, ``os.replace``
    (a temporary left by a crash is what `SessionStore` removes on --resume)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def json_number(value: float | None) -> float | None:
    """JSON has no NaN: missing numbers are written as null."""
    if value is None or not math.isfinite(value):
        return None
    return float(value)


class EventLog:
    """``events.jsonl``: one object a line, appended and flushed as each event happens."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._file = open(self.path, "a", encoding="utf-8")  # closed in close()
        self.count = 0

    def write(
        self,
        t: float,
        kind: str,
        detail: str = "",
        value: float | None = None,
        lsl_time: float | None = None,
    ) -> None:
        """One event; ``lsl_time``, its marker's LSL timestamp, is written when given
        (streams on) and left out otherwise."""
        record = {
            "schema": SCHEMA,
            "t": round(float(t), 9),
            "kind": kind,
            "detail": detail,
            "value": json_number(value),
        }
        if lsl_time is not None:
            record[LSL_TIME] = float(lsl_time)
        line = json.dumps(record, allow_nan=False)
        self._file.write(line + "\n")
        self._file.flush()
        self.count += 1

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> EventLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def repair_events(path: Path) -> bool:
    """Cut a torn last line (a crash mid-write) so every line is whole; True if cut."""
    if not path.is_file():
        return False
    data = path.read_bytes()
    if not data or data.endswith(b"\n"):
        return False
    with open(path, "r+b") as f:
        f.truncate(data.rfind(b"\n") + 1)
    return True


# --- samples --------------------------------------------------------------------------------


def sample_columns(joints: Sequence[str], n_logs: int) -> tuple[tuple[str, pa.DataType], ...]:
    """Names and types of the samples table, in order (docs/data-layout.md).

    What re-simulation feeds back — the time and the operator's axes and buttons — is kept
    at full precision. Everything the simulation and the controllers produce is stored as
    float32: 24 significant bits, about 1 µm at 10 m, far finer than any sensor of the
    quantity, and what lets the file compress; re-simulation compares at that
    precision (`atvs_study.resimulate`).
    """
    f64, f32, cols = pa.float64(), pa.float32(), []
    cols += [("step", pa.int64()), ("t", f64)]
    cols += [(f"ax_{a}", f64) for a in AXES]
    cols += [(f"btn_{b}", pa.bool_()) for b in BUTTONS]
    for prefix in ("q_", "qd_", "ref_op_", "ref_auto_", "ref_", "u_"):
        cols += [(f"{prefix}{j}", f32) for j in joints]
    cols += [(f"tip_{c}", f32) for c in "xyz"]
    cols += [(f"grapple_{c}", f32) for c in "xyz"]
    cols += [(f"grapple_{c}", f32) for c in ("qw", "qx", "qy", "qz")]
    cols += [("claw_opening", f32), ("held", pa.int32())]
    cols += [(f"log{i}_{c}", f32) for i in range(n_logs) for c in LOG_FIELDS]
    cols += [(f"guide_{c}", f32) for c in ("lx", "ly", "rx", "ry")]
    cols += [("authority", f32), ("disagreement", f32)]
    cols += [(f"closest_{c}", f32) for c in "xyz"]
    cols += [(f"carrot_{c}", f32) for c in "xyz"]
    cols += [("state", pa.string())]
    cols += [(LSL_TIME, f64)]  # the step's LSL timestamp; NaN when streams are off
    return tuple(cols)


def sample_schema(
    joints: Sequence[str],
    n_logs: int,
    metadata: Mapping[str, str] | None = None,
    resolution: Mapping[str, float] | None = None,
) -> pa.Schema:
    meta = {"schema": str(SCHEMA), **(metadata or {})}
    if resolution:
        meta[RESOLUTION_KEY] = resolution_text(resolution)
    return pa.schema(sample_columns(joints, n_logs), metadata=meta)


def sample_resolution(spec: SystemSpec, n_logs: int) -> dict[str, float]:
    """Column → the quantum a machine's samples are rounded to (docs/data-layout.md).

    Derived from the spec alone: a joint's kind says whether its position is an angle or
    a length, its role whether it belongs to the crane or to the machine carrying it
    (`JointRole.crane`). The time, the operator's axes and buttons (what re-simulation
    feeds back), ``step``, ``held``, ``state``, ``lsl_time`` and the tip (below) are never
    rounded.
    """
    res: dict[str, float] = {}
    for j in spec.joints:
        position = LENGTH_QUANTUM if j.kind is JointKind.PRISMATIC else ANGLE_QUANTUM
        fine = {"q_": position, "u_": SIGNAL_QUANTUM}
        fine |= dict.fromkeys(("qd_", "ref_op_", "ref_auto_", "ref_"), SPEED_QUANTUM)
        for prefix, quantum in fine.items():
            coarse = MACHINE_QUANTUM if prefix == "q_" else MACHINE_RATE_QUANTUM
            res[f"{prefix}{j.name}"] = quantum if j.role.crane else coarse
    # not the tip: analysis differentiates it three times (`analysis.metrics.
    # log_dimensionless_jerk`), and at 61 µm already the rounding noise moved a trial's LDLJ by
    # up to 1.6 (of about −20); at float32's own precision it stays the metric's input
    points = ("grapple", "closest", "carrot")
    res |= {f"{p}_{c}": LENGTH_QUANTUM for p in points for c in "xyz"}
    res |= {f"grapple_{c}": QUAT_QUANTUM for c in ("qw", "qx", "qy", "qz")}
    for i in range(n_logs):
        res |= {f"log{i}_{c}": LENGTH_QUANTUM for c in "xyz"}
        res |= {f"log{i}_{c}": QUAT_QUANTUM for c in ("qw", "qx", "qy", "qz")}
    res |= {f"guide_{c}": SIGNAL_QUANTUM for c in ("lx", "ly", "rx", "ry")}
    res |= dict.fromkeys(("claw_opening", "authority"), SIGNAL_QUANTUM)
    res["disagreement"] = SPEED_QUANTUM
    return res


def quantize(values: Any, quantum: float) -> np.ndarray:
    """``values`` rounded to the nearest multiple of ``quantum``, as float64 (NaN stays NaN).

    The recorder stores this cast to the column's type; re-simulation rounds the same way
    before it compares (`atvs_study.resimulate`). With a power-of-two quantum the division,
    the rounding and the product are exact."""
    return np.round(np.asarray(values, dtype=np.float64) / quantum) * quantum


def resolution_text(resolution: Mapping[str, float]) -> str:
    """The ``resolution`` metadata value: the columns grouped by their quantum, written as
    a power of two, ``{"2^-13": ["q_telescope", "grapple_x", …], …}`` (a few kB per file)."""
    groups: dict[str, list[str]] = {}
    for name, quantum in resolution.items():
        mantissa, exponent = math.frexp(quantum)
        if mantissa != 0.5:
            raise ValueError(f"the quantum of {name} must be a power of two, got {quantum!r}")
        groups.setdefault(f"2^{exponent - 1}", []).append(name)
    return json.dumps(groups, separators=(",", ":"))


def recorded_resolution(metadata: Mapping[Any, Any] | None) -> dict[str, float]:
    """Column → quantum, as a samples file's key-value metadata states it (`resolution_text`);
    {} when it states none (files written before samples were rounded, stored at their
    column's type only). A value that is not such an object raises ValueError."""
    meta = {(k.decode() if isinstance(k, bytes) else k): v for k, v in (metadata or {}).items()}
    text = meta.get(RESOLUTION_KEY)
    if text is None:
        return {}
    groups = json.loads(text.decode() if isinstance(text, bytes) else text)
    bad = ValueError(f'samples metadata {RESOLUTION_KEY!r} is not {{"2^<int>": [column, …]}}')
    if not isinstance(groups, dict):
        raise bad
    res: dict[str, float] = {}
    for key, names in groups.items():
        match = re.fullmatch(r"2\^(-?\d{1,3})", key)
        if (
            match is None
            or not isinstance(names, list)
            or not all(isinstance(n, str) for n in names)
        ):
            raise bad
        res |= dict.fromkeys(names, math.ldexp(1.0, int(match.group(1))))
    return res


_NAN3 = np.full(3, np.nan)


def row_layout(joints: Sequence[str], n_logs: int) -> tuple[str, ...]:
    """The columns of the recorder's row buffer, in the order `Recorder.record` fills them:
    first everything one concatenation of the step's arrays copies (arrays as they come,
    each log's position before all the logs' orientations), then the scalars assigned one
    by one. Every samples column but the buttons and ``state`` has a place; the flush puts
    them back in the schema's order and types (`sample_columns`)."""
    names = [f"{p}{j}" for p in ("q_", "qd_", "ref_op_", "ref_auto_", "ref_", "u_") for j in joints]
    names += [f"tip_{c}" for c in "xyz"] + [f"grapple_{c}" for c in "xyz"]
    names += [f"grapple_{c}" for c in ("qw", "qx", "qy", "qz")]
    names += [f"log{i}_{c}" for i in range(n_logs) for c in LOG_FIELDS[:3]]
    names += [f"log{i}_{c}" for i in range(n_logs) for c in LOG_FIELDS[3:]]
    names += [f"guide_{c}" for c in ("lx", "ly", "rx", "ry")]
    names += [f"closest_{c}" for c in "xyz"] + [f"carrot_{c}" for c in "xyz"]
    names += [f"ax_{a}" for a in AXES]
    names += ["step", "t", "held", LSL_TIME, "claw_opening", "authority"]
    names += ["disagreement"]  # filled at flush
    return tuple(names)


class Recorder:
    """Per-step rows into one row buffer, streamed to ``samples.arrows`` in batches.

    ``rows_per_flush`` is the number of control steps per simulated second (the
    control rate); a batch is also written when ``flush_seconds`` of wall time have
    passed since the last one, whichever comes first.
    """

    # Eight parameters on purpose: the trial folder and its shape (joints, logs, the
    # resolution of its columns), keyword-only, then the flush policy and the clock,
    # which tests replace.
    def __init__(
        self,
        trial_dir: Path,
        *,
        joints: Sequence[str],
        n_logs: int,
        rows_per_flush: int,
        resolution: Mapping[str, float] | None = None,
        metadata: Mapping[str, str] | None = None,
        flush_seconds: float = FLUSH_WALL_SECONDS,
        monotonic: Any = time.monotonic,
    ) -> None:
        if rows_per_flush < 1:
            raise ValueError("rows_per_flush must be >= 1")
        # the flush's kernel (`_fill_blocks`) loaded now, not in the trial's first flush
        # (a no-op once the trial's arbiter has loaded the kernels, as it does)
        jit.load()
        self.dir = Path(trial_dir)
        self.stream_path = self.dir / SAMPLES_STREAM
        self.parquet_path = self.dir / SAMPLES_PARQUET
        self.schema = sample_schema(joints, n_logs, metadata, resolution)
        res = dict(resolution or {})
        columns = sample_columns(joints, n_logs)
        floats32 = [n for n, kind in columns if kind == pa.float32()]
        if not set(res) <= set(floats32):
            wrong = sorted(set(res) - set(floats32))
            raise ValueError(f"resolution names columns that are not float32 samples: {wrong}")
        layout = row_layout(joints, n_logs)
        at = {name: k for k, name in enumerate(layout)}
        # The flush takes the columns of each type out of the row buffer as one block, in
        # the schema's order (`_groups`), into the batch's block of that type
        # (`_batch_blocks`); the float32 columns are rounded to their quantum (0: kept as
        # they are).
        self._groups = {
            kind: np.array([at[n] for n, t in columns if t == kind], dtype=np.int64)
            for kind in (pa.float64(), pa.float32(), pa.int64(), pa.int32())
        }
        self._quanta = np.array([res.get(n, 0.0) for n in floats32])
        # ref_op and ref_auto, for the disagreement
        self._refs = tuple(at[f"{p}{joints[0]}"] for p in ("ref_op_", "ref_auto_", "ref_"))
        self._gap = at["disagreement"]
        self._copied = at["step"]  # the concatenation fills the row up to the scalars
        self.rows = 0  # rows written to the stream so far
        self.batches = 0
        self._cap = int(rows_per_flush)
        self._flush_seconds = flush_seconds
        self._monotonic = monotonic
        self._n = 0
        # float64 as the values were handed over (exact for ``step`` and ``held`` too);
        # the flush rounds and casts
        self._rows = np.zeros((self._cap, len(layout)))
        # apart: in the concatenation their cast to float cost more than this copy (cold)
        self._btn = np.zeros((self._cap, len(BUTTONS)), dtype=bool)
        self._state: list[str] = [""] * self._cap
        self._file = pa.OSFile(str(self.stream_path), "wb")
        # Emptied into the file after every batch (`_write`): the IPC writer writes each
        # column buffer on its own, which unbuffered were ~150 write calls a batch.
        self._sink = pa.BufferedOutputStream(self._file, buffer_size=1 << 20)
        self._writer = pyarrow.ipc.new_stream(self._sink, self.schema)
        # The writer defers the schema message until the first batch; an empty batch puts
        # it on disk now, so even a trial killed before its first flush reads back.
        self._write(pa.RecordBatch.from_pylist([], schema=self.schema))
        self._blocks, self._packed, self._batch = _batch_blocks(
            self.schema, [len(g) for g in self._groups.values()], self._cap
        )
        self._state_at = self.schema.get_field_index("state")
        self._state_field = self.schema.field(self._state_at)
        # the last whole batch of one state, and that state (`_filled_batch`)
        self._uniform: tuple[str, pa.RecordBatch] | None = None
        self._last_flush = monotonic()
        self.closed = False

    def record(self, step: StepRecord, lsl_time: float = math.nan) -> None:
        """One control step; ``lsl_time`` is its sample's LSL timestamp (NaN: not sent)."""
        # Every numpy call costs about as much as the few values it copies (more in the
        # loop, where it runs cold), so the step's arrays go into the row in one
        # concatenation (`row_layout`), which also checks that their sizes add up; the
        # rest are scalar assignments into the same row.
        i = self._n
        obs, cmd, inp = step.obs, step.cmd, step.inp
        row = self._rows[i]
        np.concatenate(
            (
                obs.q,
                obs.qd,
                cmd.operator_ref,
                cmd.automation_ref,
                cmd.qd_ref,
                step.u,
                obs.tip,
                obs.grapple_pos,
                obs.grapple_quat,
                obs.log_pos.ravel(),
                obs.log_quat.ravel(),
                cmd.guidance.ravel(),
                _NAN3 if cmd.closest is None else cmd.closest,
                _NAN3 if cmd.carrot is None else cmd.carrot,
                inp.axes,
            ),
            out=row[: self._copied],
        )
        k = self._copied  # the scalars, in `row_layout`'s order
        row[k] = step.index
        row[k + 1] = step.t
        row[k + 2] = len(obs.held)
        row[k + 3] = lsl_time
        row[k + 4] = obs.claw_opening
        row[k + 5] = cmd.authority
        self._btn[i] = inp.buttons
        self._state[i] = cmd.state
        self._n = i + 1
        if self._n == self._cap or self._monotonic() - self._last_flush >= self._flush_seconds:
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows as one record batch (nothing when there are none).

        The batch's Arrow columns are made once (`_batch_blocks`), over blocks this
        fills in place: each flush only writes the rows' values into them (one kernel,
        `_fill_blocks`, rounds and casts them), slices the batch to the rows there are
        and sets the ``state`` strings. Making ~150 Arrow arrays and a batch of them anew
        every flush cost more than the rest of the flush together. The writer has copied
        the batch into the stream when `_write` returns, so the blocks are free to be
        filled again. In the loop a flush runs cold (a hundred control periods ran since
        the last), where each numpy or Arrow call costs several times its warm price:
        hence few calls.
        """
        n = self._n
        self._last_flush = self._monotonic()
        if n == 0 or self.closed:
            return
        rows = self._rows
        # ‖ref_op − ref_auto‖ per row, vectorised here rather than per step, into the row
        # buffer's place for it
        op, auto, end = self._refs
        _row_norms(rows[:n, op:auto], rows[:n, auto:end], rows[:n, self._gap])
        # one kernel for taking each type's columns out, rounding, casting and packing the
        # buttons: as numpy they were ~10 calls a flush, each slow cold in the loop
        _fill_blocks(
            rows, n, *self._groups.values(), self._quanta, *self._blocks, self._btn, self._packed
        )
        self._write(self._filled_batch(n))
        self.rows += n
        self.batches += 1
        self._n = 0

    def _filled_batch(self, n: int) -> pa.RecordBatch:
        """The batch over the filled blocks, its first ``n`` rows, with their ``state``.

        A whole batch of one state, the usual second (a task's state lasts seconds, a
        manual trial's all along), is the last such batch again, whose columns show the
        refilled blocks: making the strings' column and a batch with it cost about a
        third of a flush in the loop."""
        states = self._state
        if n == self._cap and states.count(states[0]) == n:
            last = self._uniform
            if last is not None and last[0] == states[0]:
                return last[1]
            state = _string_array(states)
            batch = self._batch.set_column(self._state_at, self._state_field, state)
            self._uniform = (states[0], batch)
            return batch
        batch = self._batch if n == self._cap else self._batch.slice(0, n)
        state = _string_array(states[:n])
        return batch.set_column(self._state_at, self._state_field, state)

    def _write(self, batch: pa.RecordBatch) -> None:
        self._writer.write_batch(batch)
        self._sink.flush()  # into the file: in the OS's hands when flush() returns

    def _end(self) -> None:
        self._writer.close()
        self._sink.close()  # flushes, and closes the file under it

    def close(self) -> int:
        """Flush, end the stream, convert it to ``samples.parquet``; returns the row count."""
        if self.closed:
            return self.rows
        self.flush()
        self._end()
        self.closed = True
        return stream_to_parquet(self.dir)

    def abandon(self) -> None:
        """Flush and close the stream without converting (the trial is being given up)."""
        if self.closed:
            return
        self.flush()
        self._end()
        self.closed = True


def _row_norms(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """‖a − b‖ of each row into ``out``: `np.linalg.norm` (axis 1) without its checks and
    conversions, the same product and the same reduction (so numpy's sum order), in
    four ufunc calls instead of about ten numpy calls (each dear cold, in the loop)."""
    d = np.subtract(a, b)
    np.sqrt(np.add.reduce(np.multiply(d, d, out=d), axis=1), out=out)


@kernel(
    "void(f8[:, ::1], i8, i8[::1], i8[::1], i8[::1], i8[::1], f8[::1], "
    "f8[:, ::1], f4[:, ::1], i8[:, ::1], i4[:, ::1], b1[:, ::1], u1[:, ::1])"
)
def _fill_blocks(rows, n, at64, at32, at_i64, at_i32, quanta, f64, f32, i64, i32, btn, packed):
    """The first ``n`` rows of the row buffer into a batch's blocks (`_batch_blocks`):
    column ``at64[c]`` into row ``c`` of ``f64``, and so on per type; a float32 column
    with a quantum ``quanta[c]`` > 0 rounded to it first; the buttons' bits packed.

    As the numpy it replaced (`quantize` and the blocks' assignments): v / q, rounded
    half to even (np.rint), times q, in float64, then the cast to the column's type
    (float32 to nearest, the integers truncated, as ``astype``); a button column's bits
    least significant first, the last byte's unused bits 0 (``np.packbits`` with
    ``bitorder="little"``)."""
    for c in range(at64.shape[0]):
        j = at64[c]
        for i in range(n):
            f64[c, i] = rows[i, j]
    for c in range(at32.shape[0]):
        j = at32[c]
        q = quanta[c]
        if q > 0.0:
            for i in range(n):
                f32[c, i] = np.float32(np.rint(rows[i, j] / q) * q)
        else:
            for i in range(n):
                f32[c, i] = np.float32(rows[i, j])
    for c in range(at_i64.shape[0]):
        j = at_i64[c]
        for i in range(n):
            i64[c, i] = np.int64(rows[i, j])
    for c in range(at_i32.shape[0]):
        j = at_i32[c]
        for i in range(n):
            i32[c, i] = np.int32(rows[i, j])
    for k in range(btn.shape[1]):
        for b in range((n + 7) // 8):
            byte = 0
            for bit in range(min(8, n - 8 * b)):
                if btn[8 * b + bit, k]:
                    byte |= 1 << bit
            packed[k, b] = byte


def _string_array(values: list[str]) -> pa.Array:
    """``pa.array(values, type=pa.string())``, from its two buffers: the text joined
    once, the offsets summed in Python. Arrow's conversion of a list, value by value,
    was the dearest line of a flush in the loop (≈ 130 µs cold for 100 values; numpy
    for the offsets ≈ 40 µs cold, against ≈ 15 for `accumulate`)."""
    try:
        text = "".join(values)
    except TypeError:  # not all strings (None: a null), as Arrow converts them
        return pa.array(values, type=pa.string())
    data = text.encode("utf-8")
    lengths = map(len, values) if len(data) == len(text) else (len(v.encode()) for v in values)
    offsets = array("i", accumulate(lengths, initial=0))
    return pa.Array.from_buffers(
        pa.string(), len(values), [None, pa.py_buffer(offsets), pa.py_buffer(data)]
    )


def _batch_blocks(
    schema: pa.Schema, counts: Sequence[int], cap: int
) -> tuple[tuple[np.ndarray, ...], np.ndarray, pa.RecordBatch]:
    """The blocks a `Recorder`'s flush fills and the batch of ``cap`` rows over them:
    one contiguous block per type (float64, float32, int64, int32; ``counts`` columns
    each, the schema's columns of that type in its order), one column a row of it and
    an Arrow slice of one array over it; the buttons' bits, each column's on its own
    bytes (Arrow's order, least significant bit first); ``state`` a placeholder the
    flush replaces. The blocks start at 0, so a batch of fewer rows (`flush` slices
    it) never shows what a longer one left behind in its unused bits."""
    types = (np.float64, np.float32, np.int64, np.int32)
    blocks = tuple(np.zeros((c, cap), dtype=t) for c, t in zip(counts, types, strict=True))
    pool: dict[str, list[pa.Array]] = {}
    for block in blocks:
        kind = pa.from_numpy_dtype(block.dtype)
        whole = pa.Array.from_buffers(kind, block.size, [None, pa.py_buffer(block)])
        pool[str(kind)] = [whole.slice(k * cap, cap) for k in range(block.shape[0])]
    width = (cap + 7) // 8
    packed = np.zeros((len(BUTTONS), width), dtype=np.uint8)
    bits = pa.py_buffer(packed)
    pool["bool"] = [
        pa.Array.from_buffers(pa.bool_(), cap, [None, bits.slice(k * width, width)])
        for k in range(len(BUTTONS))
    ]
    pool["string"] = [pa.array([""] * cap, type=pa.string())]
    arrays = [pool[str(field.type)].pop(0) for field in schema]
    return blocks, packed, pa.RecordBatch.from_arrays(arrays, schema=schema)


def read_stream(path: Path) -> pa.Table | None:
    """The batches of an Arrow IPC stream up to the last whole one; None if no schema."""
    try:
        source = pa.OSFile(str(path), "rb")
    except (FileNotFoundError, pa.ArrowIOError):
        return None
    with source:
        try:
            reader = pyarrow.ipc.open_stream(source)
        except (pa.ArrowInvalid, OSError):
            return None  # killed before the schema message was whole
        batches = []
        while True:
            try:
                batches.append(reader.read_next_batch())
            except StopIteration:
                break
            except (pa.ArrowInvalid, OSError):
                break  # a batch torn by the crash; everything before it is whole
        return pa.Table.from_batches(batches, schema=reader.schema)


def write_samples_parquet(table: pa.Table, path: Path) -> None:
    """Write a samples table the way every trial's ``samples.parquet`` is written.

    zstd with byte-stream-split floats: a slowly varying signal's sign, exponent and high
    mantissa bytes repeat from row to row, and splitting the bytes into streams lets the
    compressor see that (more so for the columns rounded to their resolution, whose low
    mantissa bytes are then 0). Only the ``state`` strings use a dictionary; ``step`` is
    0, 1, 2, … and costs almost nothing delta-encoded. zstd level 3: level 9 made the
    demo's files 2.4 % (forwarder) and 2.0 % (loader) smaller but took 80 % and 60 % more
    CPU to write them (1.08 against 0.62 and 0.49 against 0.30 ms per simulated second;
    stop 31), paid at every trial's end, where the recorder's cost is held to 10 % of
    the loop; the forwarder's demo then writes 0.47 MB per simulated minute (goal
    ≤ 0.5). Any level reads back the same (zstd decompresses every level alike).
    No min/max statistics: a file is one row group, nothing filters on them, and they
    cost about 9 kB a file. No Arrow schema blob either (``store_schema=False``):
    parquet's own types restore every column's type exactly (float32/64, int32/64,
    bool, string), and the blob, which repeats them and the metadata in base64, was
    14 kB of a 25 s forwarder trial's 210 kB; the metadata (study, trial, ``resolution``,
    ``samples_sha256``) is written as the file's key-value metadata instead.
    """
    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    encoding = dict.fromkeys(floats, "BYTE_STREAM_SPLIT")
    if "step" in table.column_names:
        encoding["step"] = "DELTA_BINARY_PACKED"
    dictionary = [n for n in table.column_names if pa.types.is_string(table.schema.field(n).type)]
    metadata = table.schema.metadata or {}
    with pq.ParquetWriter(
        path,
        table.schema,
        compression="zstd",
        compression_level=ZSTD_LEVEL,
        write_statistics=False,
        use_dictionary=dictionary,
        column_encoding=encoding,
        store_schema=False,
    ) as writer:
        writer.write_table(table)
        if metadata:
            writer.add_key_value_metadata({k.decode(): v.decode() for k, v in metadata.items()})


def stream_to_parquet(trial_dir: Path, metadata: Mapping[str, str] | None = None) -> int:
    """Convert ``samples.arrows`` to ``samples.parquet`` (atomically), then drop the stream.

    The parquet metadata gains ``samples_sha256``, the digest of the rows kept
    (`analysis.integrity`): analysis recomputes it on load, so damaged data are caught.
    Returns the number of rows kept (0 and no parquet when the stream holds no schema).
    """
    trial_dir = Path(trial_dir)
    stream, parquet = trial_dir / SAMPLES_STREAM, trial_dir / SAMPLES_PARQUET
    table = read_stream(stream)
    if table is None:
        if stream.is_file() and stream.stat().st_size == 0:
            stream.unlink()  # nothing was ever written to it
        return 0
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    meta.update(metadata or {})
    meta["schema"] = str(SCHEMA)
    meta[CHECKSUM_KEY] = samples_sha256(table)
    table = table.replace_schema_metadata(meta)
    tmp = parquet.with_name(f".{parquet.name}.{os.getpid()}.tmp")
    write_samples_parquet(table, tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, parquet)
    stream.unlink()
    return table.num_rows
