"""The checksum of a samples table: written by the recorder at trial end, checked on load.

``samples_sha256`` is the SHA-256 of the table's values, column by column in file order:
for each column its name (UTF-8) and a NUL byte, then its values — numbers as
little-endian 64-bit (integers as int64, floats as float64, so NaN's bits count),
booleans as one byte each, strings as a 4-byte little-endian length and their UTF-8
bytes — then, only when the column has nulls, one validity byte per row. It depends on
the values alone, not on how a file happens to store them (chunking, compression,
encoding, int32 vs int64), so the Arrow stream and the parquet file of one trial give
the same digest, and so does any pyarrow version.

The recorder (``atvs_study/recording.py``) puts it into the parquet file's key-value
metadata; ``analysis.load`` recomputes it from what it read. A flipped byte in a data
page that pyarrow decodes without complaint changes the digest.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

CHECKSUM_KEY = "samples_sha256"  # parquet key-value metadata


def samples_sha256(table: pa.Table) -> str:
    """The digest described in the module docstring."""
    digest = hashlib.sha256()
    for name, chunked in zip(table.column_names, table.columns, strict=True):
        digest.update(name.encode("utf-8") + b"\0")
        values = _plain_values(chunked)
        if values is not None:
            digest.update(values)
            continue
        column = chunked.combine_chunks() if chunked.num_chunks != 1 else chunked.chunk(0)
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
        else:  # floats, and anything else as float64 (the recorder writes no other kind)
            values = column.cast(pa.float64()).to_numpy(zero_copy_only=False)
            digest.update(values.astype("<f8").tobytes())
        if nulls:
            digest.update(column.is_valid().to_numpy(zero_copy_only=False).astype(np.uint8))
    return digest.hexdigest()


# the types whose values `_plain_values` takes, and the bytes the digest takes them as
_PLAIN = {
    pa.float64(): "<f8",
    pa.float32(): "<f8",
    pa.int64(): "<i8",
    pa.int32(): "<i8",
    pa.bool_(): "u1",
}


def _plain_values(column: pa.ChunkedArray) -> np.ndarray | None:
    """A column without nulls of a type the recorder writes, as the digest takes its
    values, in one numpy array: the chunks gathered by Arrow into one array, then cast
    (float32 to float64, int32 to int64: exact) only when the type differs. None for any
    other column (nulls, strings, other types: `samples_sha256`'s general path). On a
    trial of 180 batches this is half the cost of combining the chunks, casting in Arrow
    and copying twice more, the general path's way."""
    kind = _PLAIN.get(column.type)
    if kind is None or column.null_count:
        return None
    values = column.to_numpy()
    if values.dtype == np.bool_:
        return values.view(np.uint8)
    with np.errstate(invalid="ignore"):  # a signalling NaN widens quietly, as in Arrow
        return np.ascontiguousarray(values, dtype=kind)


def _string_records(column: pa.Array) -> np.ndarray:
    """A string column's bytes as the digest takes them: each value's 4-byte little-endian
    length, then its UTF-8 bytes (a null as ""). Built from Arrow's offsets and data in a
    few array operations: value by value in Python it was most of a trial's close (the
    ``state`` of 6000 rows, about 20 ms, against 10 for writing the whole file)."""
    if column.null_count:
        column = pc.fill_null(column, "")
    n = len(column)
    _, offsets_buffer, data_buffer = column.buffers()
    kind = np.int64 if pa.types.is_large_string(column.type) else np.int32
    offsets = np.frombuffer(offsets_buffer, dtype=kind)[column.offset : column.offset + n + 1]
    offsets = offsets.astype(np.int64)
    lengths = np.diff(offsets)
    out = np.empty(4 * n + int(lengths.sum()), dtype=np.uint8)
    # value i's length goes at 4 i plus the bytes of the values before it; its text follows
    at = (4 * np.arange(n) + offsets[:-1] - offsets[0])[:, None] + np.arange(4)
    out[at] = lengths.astype("<u4").view(np.uint8).reshape(n, 4)
    text = np.ones(out.size, dtype=bool)
    text[at] = False
    if data_buffer is not None:
        out[text] = np.frombuffer(data_buffer, dtype=np.uint8)[offsets[0] : offsets[-1]]
    return out
