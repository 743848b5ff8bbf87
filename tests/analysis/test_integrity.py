"""samples_sha256 against its definition (analysis/integrity.py's docstring), by hand."""

import hashlib

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest

from analysis.integrity import _string_records, samples_sha256

VALUES = ["idle", "", "grip ✓", None, "to_place", "ä" * 70, "", "idle"]


def by_definition(name: str, values: list[str | None]) -> str:
    """A one-column table's digest: its name and a NUL, each value's 4-byte little-endian
    length and UTF-8 bytes (a null as ""), then a validity byte per row if any is null."""
    digest = hashlib.sha256(name.encode() + b"\0")
    for value in values:
        data = (value or "").encode("utf-8")
        digest.update(len(data).to_bytes(4, "little") + data)
    if any(v is None for v in values):
        digest.update(bytes(v is not None for v in values))
    return digest.hexdigest()


@pytest.mark.parametrize("kind", [pa.string(), pa.large_string()])
def test_a_string_columns_digest_is_its_definition_however_the_column_is_stored(kind):
    whole = pa.array(VALUES, type=kind)
    assert samples_sha256(pa.table({"state": whole})) == by_definition("state", VALUES)
    # a slice (offset into shared buffers) and chunks hash as their values
    part = VALUES[2:7]
    assert samples_sha256(pa.table({"state": whole.slice(2, 5)})) == by_definition("state", part)
    chunked = pa.chunked_array([whole.slice(0, 3), whole.slice(3)])
    assert samples_sha256(pa.table({"state": chunked})) == by_definition("state", VALUES)
    empty = pa.array([], type=kind)
    assert samples_sha256(pa.table({"state": empty})) == by_definition("state", [])
    no_text = pa.array(["", ""], type=kind)
    assert samples_sha256(pa.table({"state": no_text})) == by_definition("state", ["", ""])


def general_digest(table: pa.Table) -> str:
    """Stop 35's samples_sha256 (one path for every column), which the plain-column
    path (`_plain_values`) must give the same digest as."""
    digest = hashlib.sha256()
    for name, column in zip(table.column_names, table.columns, strict=True):
        digest.update(name.encode("utf-8") + b"\0")
        column = column.combine_chunks() if column.num_chunks != 1 else column.chunk(0)
        nulls = column.null_count > 0
        kind = column.type
        if pa.types.is_string(kind) or pa.types.is_large_string(kind):
            digest.update(_string_records(column))
        elif pa.types.is_boolean(kind):
            values = pc.fill_null(column, False).to_numpy(zero_copy_only=False)
            digest.update(values.astype(np.uint8).tobytes())
        elif pa.types.is_integer(kind):
            values = pc.fill_null(column, 0).to_numpy(zero_copy_only=False)
            digest.update(values.astype("<i8").tobytes())
        else:
            values = column.cast(pa.float64()).to_numpy(zero_copy_only=False)
            digest.update(values.astype("<f8").tobytes())
        if nulls:
            digest.update(column.is_valid().to_numpy(zero_copy_only=False).astype(np.uint8))
    return digest.hexdigest()


def samples_like(rng, n: int):
    """A table of the recorder's column types, with −0, NaN payloads, ±inf, subnormals."""
    edges = np.array([0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 5e-324, 1e-40, 3.5e38])
    payload = np.frombuffer(np.uint64(0x7FF4_0000_0000_0001).tobytes(), dtype=np.float64)
    f64 = np.concatenate([edges, payload, rng.standard_normal(n)])[:n]
    f32_edges = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 1e-45, 1e-40, 3.4e38], np.float32)
    f32 = np.concatenate([f32_edges, rng.standard_normal(n).astype(np.float32)])
    f32_payload = np.frombuffer(np.uint32(0x7FA0_0001).tobytes(), dtype=np.float32)
    f32 = np.concatenate([f32_payload, f32])[:n]
    return pa.table(
        {
            "step": pa.array(np.arange(n, dtype=np.int64) - 3),
            "t": pa.array(rng.standard_normal(n)),
            "ax": pa.array(f64),
            "btn": pa.array(rng.random(n) < 0.5),
            "q": pa.array(f32),
            "held": pa.array(rng.integers(-(2**31), 2**31, n).astype(np.int32)),
            "state": pa.array([VALUES[k % 3] or "" for k in range(n)]),
        }
    )


@pytest.mark.parametrize("n", [0, 1, 7, 100, 1001])
@pytest.mark.parametrize("layout", ["one chunk", "batches", "sliced batches"])
def test_plain_columns_digest_as_the_general_path_does(n, layout):
    table = samples_like(np.random.default_rng(n), n)
    if layout == "batches":
        table = pa.Table.from_batches(table.to_batches(max_chunksize=13), schema=table.schema)
    elif layout == "sliced batches":  # chunks at offsets into their buffers, not byte-aligned
        parts = [table.slice(k, 11) for k in range(0, n, 11)]
        table = pa.concat_tables(parts) if parts else table
    assert samples_sha256(table) == general_digest(table)


def test_plain_columns_with_nulls_take_the_general_path():
    table = pa.table({"q": pa.array([1.5, None, -0.0], type=pa.float32()), "k": [1, None, 3]})
    assert samples_sha256(table) == general_digest(table)
    # and the digest is not that of the same column without its nulls
    plain = pa.table({"q": pa.array([1.5, np.nan, -0.0], type=pa.float32()), "k": [1, 0, 3]})
    assert samples_sha256(table) != samples_sha256(plain)


def test_plain_columns_case_tells_a_narrowed_or_normalised_digest_apart():
    """Variants the plain path could slip into: float32 hashed as its 4 bytes, or values
    normalised on the way (−0 to +0, NaN payloads to numpy's NaN): each changes a digest."""
    table = samples_like(np.random.default_rng(3), 100)
    want = general_digest(table)
    q = table.column("q").to_numpy()
    assert general_digest(table.select(["q"])) != hashlib.sha256(b"q\0" + q.tobytes()).hexdigest()
    assert samples_sha256(table) == want
    ax = table.column("ax").to_numpy()
    at = table.schema.get_field_index("ax")
    normalised = table.set_column(at, "ax", pa.array(np.where(np.isnan(ax), np.nan, ax) + 0.0))
    assert general_digest(normalised) != want
