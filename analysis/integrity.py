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
    for name, column in zip(table.column_names, table.columns, strict=True):
        digest.update(name.encode("utf-8") + b"\0")
        column = column.combine_chunks() if column.num_chunks != 1 else column.chunk(0)
        nulls = column.null_count > 0
        kind = column.type
        if pa.types.is_string(kind) or pa.types.is_large_string(kind):
            for value in column.to_pylist():
                data = (value or "").encode("utf-8")
                digest.update(len(data).to_bytes(4, "little") + data)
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
