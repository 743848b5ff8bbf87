"""The recorder's flush pieces against the numpy and Arrow calls they replaced (stop 36).

Each reference below is a copy of the code the piece replaced (`Recorder.flush` at
stop 35): the columns taken out of the row buffer per type, rounded to their quantum
and cast into the batch's blocks, the buttons packed; the disagreement's
`np.linalg.norm`; the ``state`` strings through `pa.array`. Compared bit for bit (float
bits, NaN payloads and −0 included), on random rows and on edge rows: ±0, NaN, ±inf,
values beyond float32, subnormals, ties of the rounding to a quantum and of the cast to
float32. Each test also checks that its case table tells a rounding variant apart, so a
piece that rounded so would fail it.
"""

import math

import numpy as np
import pyarrow as pa
import pyarrow.ipc
import pytest

from atvs_study.recording import _fill_blocks, _row_norms, _string_array, quantize
from sims import jit

QUANTA = (2.0**-13, 2.0**-16, 2.0**-12, 2.0**-14, 2.0**-10, 2.0**-6)


TYPES = (np.float64, np.float32, np.int64, np.int32)


def new_blocks(shapes):
    return [np.zeros(s, dtype=t) for s, t in zip(shapes, TYPES, strict=True)]


def reference_blocks(rows, n, groups, quanta, shapes, btn, rounding=quantize):
    """Stop 35's flush, the lines `_fill_blocks` replaced (the norm set beforehand)."""
    f64, f32, i64, i32 = (rows[:n].T[at] for at in groups)
    if quanta.any():
        k = quanta > 0
        f32[k] = rounding(f32[k], quanta[k, None])
    blocks = new_blocks(shapes)
    for block, cols in zip(blocks, (f64, f32, i64, i32), strict=True):
        block[:, :n] = cols
    packed = np.zeros((btn.shape[1], (shapes[0][1] + 7) // 8), dtype=np.uint8)
    packed[:, : (n + 7) // 8] = np.packbits(btn[:n].T, axis=1, bitorder="little")
    return blocks, packed


def half_up(values, quantum):
    """A rounding variant of `quantize`: the quantum's multiples rounded half up."""
    return np.floor(np.asarray(values, dtype=np.float64) / quantum + 0.5) * quantum


def edge_values(rng, quantum):
    """Values a column may hold that round or cast at an edge."""
    f32_tie = 1.0 + 2.0**-24  # halfway between two float32s: to even (1.0)
    f32_tie_up = 1.0 + 3 * 2.0**-24  # halfway: to even (1 + 2^-22)
    nan_payload = np.frombuffer(np.uint64(0x7FF8_0000_DEAD_BEEF).tobytes(), dtype=np.float64)[0]
    fixed = [0.0, -0.0, math.nan, -math.nan, nan_payload, math.inf, -math.inf, 1e300, -1e300]
    fixed += [3.4028235e38, 3.4028236e38, 3.5e38, 5e-324, -5e-324, 1e-40, 2.0**-149, 2.0**-150]
    fixed += [f32_tie, -f32_tie, f32_tie_up, 2.0**53, 2.0**53 + 2]
    ties = [(k + 0.5) * quantum for k in (-3, -2, -1, 0, 1, 2, 3, 1000, 1001)]
    near = [quantum * 0.5 * (1 + 2.0**-52), quantum * 0.5 * (1 - 2.0**-53), -quantum * 0.5]
    return np.array(fixed + ties + near + list(rng.standard_normal(8)))


def make_case(rng, n, cap, n64, n32, n_i64, n_i32, n_btn, edge=False):
    width = n64 + n32 + n_i64 + n_i32 + 3  # a few columns no group takes
    rows = rng.standard_normal((cap, width)) * rng.choice([1e-3, 1.0, 50.0], (cap, width))
    order = rng.permutation(width)
    groups = np.split(order[: width - 3], np.cumsum([n64, n32, n_i64]))
    groups = [np.ascontiguousarray(g, dtype=np.int64) for g in groups]
    quanta = np.array([QUANTA[k % len(QUANTA)] if k % 4 else 0.0 for k in range(n32)])
    if edge:
        for c, j in enumerate(groups[1]):
            q = quanta[c] or QUANTA[0]
            values = edge_values(rng, q)
            rows[:, j] = np.resize(rng.permutation(values), cap)
        for j in groups[0]:
            rows[:, j] = np.resize(edge_values(rng, 1.0), cap)
    for j in groups[2]:
        rows[:, j] = rng.integers(-(2**53), 2**53, cap).astype(np.float64)
    for j in groups[3]:
        rows[:, j] = rng.integers(-(2**31), 2**31, cap).astype(np.float64)
    btn = rng.random((cap, n_btn)) < 0.5
    shapes = [(len(g), cap) for g in groups]
    return rows, groups, quanta, shapes, btn


def run_kernel(rows, n, groups, quanta, shapes, btn):
    blocks = new_blocks(shapes)
    packed = np.zeros((btn.shape[1], (shapes[0][1] + 7) // 8), dtype=np.uint8)
    _fill_blocks(rows, n, *groups, quanta, *blocks, btn, packed)
    return blocks, packed


def same_bits(a, b):
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def differing(got, want):
    (blocks, packed), (ref_blocks, ref_packed) = got, want
    bad = [
        k for k, (x, y) in enumerate(zip(blocks, ref_blocks, strict=True)) if not same_bits(x, y)
    ]
    return bad + (["buttons"] if not same_bits(packed, ref_packed) else [])


CASES = [  # (n, cap, float64, float32, int64, int32, buttons, edge rows)
    (100, 100, 7, 60, 1, 1, 12, False),
    (100, 100, 7, 60, 1, 1, 12, True),
    (37, 100, 7, 60, 1, 1, 12, True),
    (1, 100, 7, 60, 1, 1, 12, True),
    (0, 100, 7, 60, 1, 1, 12, False),
    (8, 8, 3, 9, 1, 1, 3, True),
    (9, 16, 3, 9, 1, 1, 3, True),
    (250, 250, 7, 140, 1, 1, 12, True),
    (5, 5, 0, 4, 0, 0, 0, True),  # no column of some types
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_fill_blocks_is_the_numpy_it_replaced_bit_for_bit(case):
    rng = np.random.default_rng(100 + case)
    n, cap, *sizes, edge = CASES[case]
    rows, groups, quanta, shapes, btn = make_case(rng, n, cap, *sizes, edge=edge)
    before = rows.copy()
    with np.errstate(all="ignore"):
        want = reference_blocks(rows, n, groups, quanta, shapes, btn)
    got = run_kernel(rows, n, groups, quanta, shapes, btn)
    assert differing(got, want) == []
    assert same_bits(rows, before)  # the row buffer is left alone


def test_fill_blocks_case_table_tells_half_up_rounding_apart():
    """The edge rows hold the quantum's ties: rounding them half up gives other floats."""
    told = 0
    for case, (n, cap, *sizes, edge) in enumerate(CASES):
        if not edge or n == 0:
            continue
        rng = np.random.default_rng(100 + case)
        rows, groups, quanta, shapes, btn = make_case(rng, n, cap, *sizes, edge=edge)
        with np.errstate(all="ignore"):
            want = reference_blocks(rows, n, groups, quanta, shapes, btn)
            variant = reference_blocks(rows, n, groups, quanta, shapes, btn, half_up)
        told += bool(differing(variant, want))
    assert told >= 5


def test_fill_blocks_compiled_and_as_python_agree():
    """The kernel's Python (what a platform without numba runs) gives the same blocks."""
    jit.load()
    rng = np.random.default_rng(7)
    rows, groups, quanta, shapes, btn = make_case(rng, 100, 100, 7, 60, 1, 1, 12, edge=True)
    got = run_kernel(rows, 100, groups, quanta, shapes, btn)
    blocks = new_blocks(shapes)
    packed = np.zeros((12, 13), dtype=np.uint8)
    with np.errstate(all="ignore"):
        _fill_blocks.py_func(rows, 100, *groups, quanta, *blocks, btn, packed)
    assert differing(got, (blocks, packed)) == []


def norm_cases(rng, joints):
    a = rng.standard_normal((64, joints)) * rng.choice([1e-3, 1.0, 1e3], (64, joints))
    b = rng.standard_normal((64, joints))
    edges = [0.0, -0.0, math.nan, math.inf, -math.inf, 1e200, 1e-200, 5e-324, 1e154, -1e154]
    a[:40] = rng.choice(edges, (40, joints))
    b[:20] = rng.choice(edges, (20, joints))
    return a, b


@pytest.mark.parametrize("joints", [1, 4, 7, 8, 9, 16])
def test_row_norms_are_np_linalg_norm_bit_for_bit(joints):
    rng = np.random.default_rng(joints)
    a, b = norm_cases(rng, joints)
    rows = np.concatenate([a, b, np.zeros((64, 1))], axis=1)  # strided views, as the flush's
    out = rows[:, -1]
    with np.errstate(all="ignore"):
        _row_norms(rows[:, :joints], rows[:, joints : 2 * joints], out)
        want = np.linalg.norm(a - b, axis=1)
    assert same_bits(out, want)


def test_row_norms_cases_tell_another_sum_order_apart():
    """Summed from the last joint (a rounding variant of numpy's order), the norms differ."""
    rng = np.random.default_rng(4)
    a, b = norm_cases(rng, 4)
    d = a - b
    with np.errstate(all="ignore"):
        variant = np.sqrt(((d[:, 3] ** 2 + d[:, 2] ** 2) + d[:, 1] ** 2) + d[:, 0] ** 2)
        assert not same_bits(variant, np.linalg.norm(d, axis=1))


STATES = [
    ["manual:manual"] * 100,
    ["blending:reach", "blending:grip", "blending:grip ✓", "", "ä" * 70, "blending:lift"] * 3,
    [""] * 5,
    ["x"],
    [],
    ["grip ✓", "ä", ""],
]


def ipc_bytes(array):
    sink = pa.BufferOutputStream()
    batch = pa.RecordBatch.from_arrays([array], names=["state"])
    with pyarrow.ipc.new_stream(sink, batch.schema) as writer:
        writer.write_batch(batch)
        writer.write_batch(batch.slice(0, max(0, len(array) - 1)))
    return sink.getvalue().to_pybytes()


@pytest.mark.parametrize("values", [*STATES, ["a", None, "b"]])
def test_string_array_is_pa_array(values):
    got, want = _string_array(values), pa.array(values, type=pa.string())
    assert got.type == want.type and got.null_count == values.count(None)
    assert got.equals(want) and got.to_pylist() == values
    assert ipc_bytes(got) == ipc_bytes(want)  # the stream's bytes too


def test_string_array_cases_tell_characters_from_bytes():
    """Offsets counted in characters (a variant) do not give the non-ASCII values back."""
    values = STATES[1]
    offsets = np.concatenate([[0], np.cumsum([len(v) for v in values])]).astype(np.int32)
    data = "".join(values).encode()
    variant = pa.Array.from_buffers(
        pa.string(), len(values), [None, pa.py_buffer(offsets), pa.py_buffer(data)]
    )
    assert not variant.equals(pa.array(values, type=pa.string()))
