"""Recorder round trip, the stream after a simulated crash, events and atomic JSON."""

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

import sims
from atvs_study.command import Command
from atvs_study.data_layout import SAMPLES_PARQUET, SAMPLES_STREAM
from atvs_study.loop import StepRecord
from atvs_study.operators.base import AXES, BUTTONS, OperatorInput
from atvs_study.recording import (
    ANGLE_QUANTUM,
    LENGTH_QUANTUM,
    MACHINE_QUANTUM,
    MACHINE_RATE_QUANTUM,
    RESOLUTION_KEY,
    EventLog,
    Recorder,
    read_stream,
    recorded_resolution,
    repair_events,
    resolution_text,
    sample_columns,
    sample_resolution,
    stream_to_parquet,
    write_json_atomic,
)
from sims.base import JointKind, JointRole, Observation

JOINTS = ("trolley", "hoist", "rotator", "claw")
N_LOGS = 2


def make_steps(n: int, seed: int = 0) -> list[StepRecord]:
    rng = np.random.default_rng(seed)
    steps = []
    for i in range(n):
        r = lambda *shape: rng.standard_normal(shape)  # noqa: E731
        obs = Observation(
            t=i * 0.01,
            q=r(4),
            qd=r(4),
            tip=r(3),
            grapple_pos=r(3),
            grapple_quat=r(4),
            claw_opening=float(rng.uniform()),
            log_pos=r(N_LOGS, 3),
            log_quat=r(N_LOGS, 4),
            held=(0,) if i % 3 == 0 else (),
        )
        op, auto = r(4), r(4)
        cmd = Command(
            qd_ref=r(4),
            operator_ref=op,
            automation_ref=auto,
            authority=float(rng.uniform()),
            guidance=r(2, 2),
            state=f"state{i % 4}",
            closest=r(3) if i % 2 else None,
            carrot=r(3) if i % 5 else None,
        )
        inp = OperatorInput(r(len(AXES)), rng.uniform(size=len(BUTTONS)) > 0.5)
        steps.append(StepRecord(i, obs.t, obs, inp, cmd, r(4)))
    return steps


def expected_columns(steps: list[StepRecord]) -> dict[str, np.ndarray]:
    col: dict[str, list] = {name: [] for name, _ in sample_columns(JOINTS, N_LOGS)}
    nan3 = np.full(3, np.nan)
    for s in steps:
        o, c = s.obs, s.cmd
        col["step"].append(s.index)
        col["t"].append(s.t)
        for k, a in enumerate(AXES):
            col[f"ax_{a}"].append(s.inp.axes[k])
        for k, b in enumerate(BUTTONS):
            col[f"btn_{b}"].append(bool(s.inp.buttons[k]))
        for prefix, values in (
            ("q_", o.q),
            ("qd_", o.qd),
            ("ref_op_", c.operator_ref),
            ("ref_auto_", c.automation_ref),
            ("ref_", c.qd_ref),
            ("u_", s.u),
        ):
            for k, j in enumerate(JOINTS):
                col[f"{prefix}{j}"].append(values[k])
        for k, a in enumerate("xyz"):
            col[f"tip_{a}"].append(o.tip[k])
            col[f"grapple_{a}"].append(o.grapple_pos[k])
            col[f"closest_{a}"].append((nan3 if c.closest is None else c.closest)[k])
            col[f"carrot_{a}"].append((nan3 if c.carrot is None else c.carrot)[k])
        for k, a in enumerate(("qw", "qx", "qy", "qz")):
            col[f"grapple_{a}"].append(o.grapple_quat[k])
        col["claw_opening"].append(o.claw_opening)
        col["held"].append(len(o.held))
        for i in range(N_LOGS):
            pose = np.concatenate([o.log_pos[i], o.log_quat[i]])
            for k, f in enumerate(("x", "y", "z", "qw", "qx", "qy", "qz")):
                col[f"log{i}_{f}"].append(pose[k])
        for k, g in enumerate(("lx", "ly", "rx", "ry")):
            col[f"guide_{g}"].append(c.guidance.reshape(4)[k])
        col["authority"].append(c.authority)
        col["disagreement"].append(c.disagreement)
        col["state"].append(c.state)
        col["lsl_time"].append(np.nan)  # nothing sent on LSL
    return {k: np.asarray(v) for k, v in col.items()}


def assert_table_equals(table, steps, resolution=None):
    """Every column is what was recorded: re-simulation's inputs at full precision, what the
    simulation made at float32 — rounded once to its quantum when ``resolution`` names one
    (computed here independently: the nearest multiple, by ``math``), then to its type."""
    expected = expected_columns(steps)
    resolution = resolution or {}
    assert table.column_names == list(expected)
    for name, values in expected.items():
        got = table.column(name).to_numpy(zero_copy_only=False)
        if values.dtype.kind == "f":
            full = name in ("t", "lsl_time") or name.startswith("ax_")
            assert got.dtype == (np.float64 if full else np.float32), name
            if name in resolution:
                q = resolution[name]
                values = np.array([v if math.isnan(v) else round(v / q) * q for v in values])
            np.testing.assert_array_equal(got, values.astype(got.dtype), err_msg=name)
        else:
            np.testing.assert_array_equal(got, values, err_msg=name)


def test_samples_parquet_equals_what_was_recorded(tmp_path):
    steps = make_steps(23)
    rec = Recorder(
        tmp_path, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=7, metadata={"study": "s"}
    )
    for s in steps:
        rec.record(s)
    assert rec.batches == 3  # 3 full batches of 7 went to the stream while recording
    assert rec.close() == 23
    assert not (tmp_path / SAMPLES_STREAM).exists()
    table = pq.read_table(tmp_path / SAMPLES_PARQUET)
    meta = table.schema.metadata
    assert meta[b"schema"] == b"1" and meta[b"study"] == b"s"
    assert_table_equals(table, steps)
    assert str(table.schema.field("held").type) == "int32"
    assert str(table.schema.field("btn_start").type) == "bool"
    # parquet's own types restore every column: no Arrow schema blob repeats them
    assert b"ARROW:schema" not in pq.ParquetFile(tmp_path / SAMPLES_PARQUET).metadata.metadata


@pytest.mark.parametrize("rows_per_flush", [9, 100])
def test_batches_longer_than_a_byte_of_bits_keep_every_column(tmp_path, rows_per_flush):
    # a batch of the study's length (100 rows: 1 s at 100 Hz) and one just past 8 rows,
    # where a boolean column's bits spill into a second byte
    steps = make_steps(123, seed=5)
    rec = Recorder(tmp_path, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=rows_per_flush)
    for s in steps:
        rec.record(s)
    assert rec.close() == 123
    assert_table_equals(pq.read_table(tmp_path / SAMPLES_PARQUET), steps)


def test_each_batch_holds_its_own_rows_though_the_flush_refills_its_blocks(tmp_path):
    # the batch's Arrow columns are made once over blocks every flush fills again: a
    # batch read back after later ones were written, a short one (forced by the wall
    # clock) between full ones, and the trial's short last one all hold their own rows
    import pyarrow as pa
    import pyarrow.ipc

    now = [0.0]
    steps = make_steps(40, seed=8)
    resolution = sample_resolution(sims.make("loader2d-v1").spec, N_LOGS)
    rec = Recorder(
        tmp_path,
        joints=JOINTS,
        n_logs=N_LOGS,
        rows_per_flush=16,
        resolution=resolution,
        monotonic=lambda: now[0],
    )
    for k, s in enumerate(steps):
        now[0] += 2.0 if k == 19 else 0.0  # rows 16-19: flushed by the clock, 4 rows
        rec.record(s)
    rec.abandon()  # the last 4 rows flushed, the stream left as it is
    with pa.OSFile(str(tmp_path / SAMPLES_STREAM), "rb") as f:
        batches = [b for b in pyarrow.ipc.open_stream(f) if b.num_rows]
    assert [b.num_rows for b in batches] == [16, 4, 16, 4]
    start = 0
    for b in batches:
        part = pa.Table.from_batches([b])
        assert_table_equals(part, steps[start : start + b.num_rows], resolution)
        start += b.num_rows


def test_batches_of_one_state_and_of_several_hold_their_own_states(tmp_path):
    # a whole batch of one state reuses the last such batch (`Recorder._filled_batch`):
    # the same state again, another one, a mixed batch between, the first state after
    # the mixed one, and a short last batch of that state; each read back on its own
    import dataclasses

    import pyarrow as pa
    import pyarrow.ipc

    states = ["a"] * 8 + ["b"] * 4 + ["a", "b", "a", "a"] + ["a"] * 4 + ["b"] * 4 + ["a"] * 2
    steps = [
        dataclasses.replace(s, cmd=dataclasses.replace(s.cmd, state=state))
        for s, state in zip(make_steps(len(states), seed=9), states, strict=True)
    ]
    rec = Recorder(tmp_path, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=4)
    for s in steps:
        rec.record(s)
    rec.abandon()
    with pa.OSFile(str(tmp_path / SAMPLES_STREAM), "rb") as f:
        batches = [b for b in pyarrow.ipc.open_stream(f) if b.num_rows]
    assert [b.num_rows for b in batches] == [4] * 6 + [2]
    start = 0
    for b in batches:
        part = pa.Table.from_batches([b])
        assert part.column("state").to_pylist() == states[start : start + b.num_rows]
        assert_table_equals(part, steps[start : start + b.num_rows])
        start += b.num_rows


def test_parquet_carries_the_checksum_of_its_rows(tmp_path):
    from analysis.integrity import CHECKSUM_KEY, samples_sha256

    steps = make_steps(23, seed=2)
    rec = Recorder(tmp_path, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=7)
    for s in steps:
        rec.record(s)
    stream = read_stream(tmp_path / SAMPLES_STREAM)  # 3 batches of 7 (the last 2 buffered)
    rec.close()
    table = pq.read_table(tmp_path / SAMPLES_PARQUET)
    digest = table.schema.metadata[CHECKSUM_KEY.encode()].decode()
    assert digest == samples_sha256(table)
    # by value, not by storage: the stream's chunked 21 rows hash like the parquet's first 21
    assert samples_sha256(stream) == samples_sha256(table.slice(0, 21))
    changed = table.set_column(
        table.column_names.index("tip_x"),
        "tip_x",
        [np.nextafter(table.column("tip_x").to_numpy(), 1.0)],
    )
    assert samples_sha256(changed) != digest


def test_stream_is_readable_after_a_crash_up_to_the_last_whole_batch(tmp_path):
    steps = make_steps(20, seed=1)
    rec = Recorder(tmp_path, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=5)
    for s in steps[:17]:
        rec.record(s)  # 3 batches flushed, 2 rows still buffered: lost in a crash
    stream = tmp_path / SAMPLES_STREAM
    whole = read_stream(stream)  # the writer never closed: no end-of-stream marker
    assert whole.num_rows == 15
    assert_table_equals(whole, steps[:15])

    # A crash in the middle of writing the 4th batch: the file ends inside it.
    size_3 = stream.stat().st_size
    for s in steps[17:]:
        rec.record(s)
    assert stream.stat().st_size > size_3
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    data = stream.read_bytes()
    (crashed / SAMPLES_STREAM).write_bytes(data[: size_3 + (len(data) - size_3) // 2])
    torn = read_stream(crashed / SAMPLES_STREAM)
    assert torn.num_rows == 15
    assert_table_equals(torn, steps[:15])
    assert stream_to_parquet(crashed, {"recovered": "true"}) == 15
    table = pq.read_table(crashed / SAMPLES_PARQUET)
    assert table.schema.metadata[b"recovered"] == b"true"
    assert not (crashed / SAMPLES_STREAM).exists()

    # Torn inside the schema message: nothing to keep.
    (crashed / SAMPLES_STREAM).write_bytes(data[:10])
    assert read_stream(crashed / SAMPLES_STREAM) is None
    rec.close()


def test_wall_clock_forces_a_flush_within_a_second(tmp_path):
    now = [0.0]

    def monotonic():
        return now[0]

    rec = Recorder(tmp_path, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=1000, monotonic=monotonic)
    steps = make_steps(6)
    for s in steps:
        now[0] += 0.3
        rec.record(s)
    # Flushed when ≥ 1 s had passed: after rows 4 (t=1.2) → one batch of 4 rows.
    assert (rec.batches, rec.rows) == (1, 4)
    assert rec.close() == 6


def test_zero_rows_and_zero_logs(tmp_path):
    rec = Recorder(tmp_path, joints=("x",), n_logs=0, rows_per_flush=10)
    assert rec.close() == 0
    table = pq.read_table(tmp_path / SAMPLES_PARQUET)
    assert table.num_rows == 0 and "log0_x" not in table.column_names


def test_events_are_flushed_as_they_happen_and_torn_lines_are_cut(tmp_path):
    path = tmp_path / "events.jsonl"
    log = EventLog(path)
    log.write(1.5, "collision", "log0|pole_a_left", 35.2)
    log.write(2.0, "grasp", "log0", float("nan"))
    lines = path.read_text().splitlines()  # readable before close
    assert [json.loads(x) for x in lines] == [
        {"schema": 1, "t": 1.5, "kind": "collision", "detail": "log0|pole_a_left", "value": 35.2},
        {"schema": 1, "t": 2.0, "kind": "grasp", "detail": "log0", "value": None},
    ]
    log.close()
    with open(path, "a") as f:
        f.write('{"schema": 1, "t": 3.0, "ki')
    assert repair_events(path)
    assert len(path.read_text().splitlines()) == 2
    assert not repair_events(path)


def test_json_is_replaced_atomically(tmp_path):
    path = tmp_path / "session.json"
    write_json_atomic(path, {"a": 1})
    write_json_atomic(path, {"a": 2, "x": np.float64(0.5), "v": np.arange(2)})
    assert json.loads(path.read_text()) == {"a": 2, "x": 0.5, "v": [0, 1]}
    assert [p.name for p in tmp_path.iterdir()] == ["session.json"]
    with pytest.raises(ValueError):
        write_json_atomic(path, {"bad": float("nan")})
    assert json.loads(path.read_text())["a"] == 2  # the old file survives a failed write


def test_recorder_copies_values_not_references(tmp_path):
    steps = make_steps(4)
    rec = Recorder(tmp_path, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=100)
    for s in steps:
        rec.record(s)
    before = steps[0].obs.q.copy()
    steps[0].obs.q[:] = 99.0  # the caller reuses its arrays after record()
    rec.close()
    table = pq.read_table(tmp_path / SAMPLES_PARQUET)
    got = [table.column(f"q_{j}")[0].as_py() for j in JOINTS]
    np.testing.assert_array_equal(got, before.astype(np.float32))


# --- resolution ---------------------------------------------------------------------------------


def test_samples_are_stored_at_the_resolution_the_file_states(tmp_path):
    resolution = sample_resolution(sims.make("loader2d-v1").spec, N_LOGS)
    assert [j for j in JOINTS if f"q_{j}" not in resolution] == []
    steps = make_steps(23, seed=3)
    rec = Recorder(tmp_path, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=7, resolution=resolution)
    for s in steps:
        rec.record(s)
    stream = read_stream(tmp_path / SAMPLES_STREAM)
    assert_table_equals(stream, steps[:21], resolution)  # the stream holds the rounded values
    rec.close()
    table = pq.read_table(tmp_path / SAMPLES_PARQUET)
    assert recorded_resolution(table.schema.metadata) == resolution
    assert_table_equals(table, steps, resolution)
    # rounding changed the values: multiples of 0.12 mm, within half of it of what was given
    got = table.column("grapple_x").to_numpy().astype(float)
    given = np.array([s.obs.grapple_pos[0] for s in steps])
    assert np.all(got / LENGTH_QUANTUM == np.round(got / LENGTH_QUANTUM))
    assert not np.array_equal(got, given.astype(np.float32))
    assert np.max(np.abs(got - given)) <= LENGTH_QUANTUM / 2
    # the tip, which analysis differentiates three times, only to float32
    tip = np.array([s.obs.tip[0] for s in steps], dtype=np.float32)
    np.testing.assert_array_equal(table.column("tip_x").to_numpy(), tip)


def test_resolution_of_other_columns_is_refused(tmp_path):
    for wrong in ({"t": 2.0**-14}, {"ax_left_x": 2.0**-14}, {"q_boom": 2.0**-17}):
        with pytest.raises(ValueError, match="not float32 samples"):
            Recorder(tmp_path, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=7, resolution=wrong)
    with pytest.raises(ValueError, match="power of two"):
        Recorder(
            tmp_path, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=7, resolution={"q_hoist": 1e-4}
        )


def test_unrounded_recorder_states_no_resolution(tmp_path):
    rec = Recorder(tmp_path, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=7)
    for s in make_steps(3):
        rec.record(s)
    rec.close()
    meta = pq.read_table(tmp_path / SAMPLES_PARQUET).schema.metadata
    assert RESOLUTION_KEY.encode() not in meta and recorded_resolution(meta) == {}


@pytest.mark.parametrize("system", ["loader2d-v1", "forwarder830-v1"])
def test_resolution_follows_the_spec_and_spares_what_resimulation_feeds_back(system):
    spec = sims.make(system).spec
    res = sample_resolution(spec, 1)
    columns = dict(sample_columns(spec.joint_names, 1))
    never = {"step", "t", "held", "state", "lsl_time", "tip_x", "tip_y", "tip_z"}
    never |= {c for c in columns if c.startswith(("ax_", "btn_"))}
    # every float32 column but the tip (LDLJ's input) is rounded: never the inputs, t, the
    # LSL clock
    floats = {c for c, kind in columns.items() if str(kind) == "float"}
    assert set(res) == floats - never and floats & never == {"tip_x", "tip_y", "tip_z"}
    for c, q in res.items():
        assert math.frexp(q)[0] == 0.5, f"{c}: {q} is not a power of two"
    for j in spec.joints:
        position = ANGLE_QUANTUM if j.kind is JointKind.HINGE else LENGTH_QUANTUM
        if j.role.crane:  # far finer than a crane's sensors and valve drivers
            assert res[f"q_{j.name}"] == position
            assert position <= (2e-5 if j.kind is JointKind.HINGE else 2e-4)  # rad, m
            assert res[f"qd_{j.name}"] <= 1e-3  # an encoder differentiated: ≥ 0.04 rad/s
            assert res[f"u_{j.name}"] <= 1e-4  # a 12-bit valve command: 2.4e-4
        else:  # the machine's steering and wheels
            assert res[f"q_{j.name}"] == MACHINE_QUANTUM <= 1e-3  # rad
            prefixes = ("qd_", "ref_op_", "ref_auto_", "ref_", "u_")
            assert {res[f"{p}{j.name}"] for p in prefixes} == {MACHINE_RATE_QUANTUM}
        for limit in (j.lower, j.upper):  # exact in float32 over the joint's whole range
            assert not math.isfinite(limit) or abs(limit) / res[f"q_{j.name}"] < 2**24
    machine = [j.name for j in spec.joints if not j.role.crane]
    if system == "forwarder830-v1":
        assert "steer" in machine and len(machine) == 9  # steering and eight wheels
        assert {j.role for j in spec.joints if not j.role.crane} == {
            JointRole.STEER,
            JointRole.WHEEL,
        }
    else:
        assert machine == []


def test_resolution_metadata_round_trips_and_refuses_other_shapes():
    res = {"q_a": 2.0**-17, "tip_x": 2.0**-14, "u_a": 2.0**-16, "q_w": 2.0**-10}
    text = resolution_text(res)
    assert json.loads(text)["2^-17"] == ["q_a"]
    assert recorded_resolution({RESOLUTION_KEY.encode(): text.encode()}) == res
    with pytest.raises(ValueError, match="power of two"):
        resolution_text({"q_a": 1e-4})
    for bad in ('["q_a"]', '{"1e-4": ["q_a"]}', '{"2^-14": "q_a"}', '{"2^-14": [3]}', "{"):
        with pytest.raises(ValueError):
            recorded_resolution({RESOLUTION_KEY: bad})


def smooth_steps(n: int) -> list[StepRecord]:
    """A crane-like recording: every value a slow sinusoid of its own phase (0.01 s steps)."""
    steps = make_steps(n, seed=4)

    def wave(t: float, k: int, size: int) -> np.ndarray:
        return np.sin(0.3 * t + np.arange(size) + k)

    for s in steps:
        for k, a in enumerate((s.obs.q, s.obs.qd, s.obs.grapple_pos, s.obs.log_pos, s.u)):
            a.reshape(-1)[:] = wave(s.t, k, a.size)
        s.obs.grapple_quat[:] = wave(s.t, 9, 4) / np.linalg.norm(wave(s.t, 9, 4))
    return steps


def test_rounded_samples_compress_with_zstd_and_byte_stream_split(tmp_path):
    sizes = {}
    for rounded in (False, True):
        folder = tmp_path / str(rounded)
        folder.mkdir()
        resolution = sample_resolution(sims.make("loader2d-v1").spec, N_LOGS) if rounded else None
        rec = Recorder(folder, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=100,
                       resolution=resolution)  # fmt: skip
        for s in smooth_steps(2000):
            rec.record(s)
        rec.close()
        md = pq.ParquetFile(folder / SAMPLES_PARQUET).metadata
        chunks = {
            md.schema.column(i).name: md.row_group(0).column(i) for i in range(md.num_columns)
        }
        assert {c.compression for c in chunks.values()} == {"ZSTD"}
        assert not any(c.is_stats_set for c in chunks.values())  # nothing filters on them
        assert "BYTE_STREAM_SPLIT" in chunks["q_hoist"].encodings
        assert "DELTA_BINARY_PACKED" in chunks["step"].encodings
        smooth = [n for n in chunks if n.startswith(("q_", "qd_", "u_", "grapple_", "log"))]
        sizes[rounded] = sum(chunks[n].total_compressed_size for n in smooth)
    # the rounded columns' low mantissa bytes are 0: a smooth signal costs far less
    assert sizes[True] < 0.8 * sizes[False], sizes  # 0.66 with pyarrow 26
