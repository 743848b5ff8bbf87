"""samples_sha256 against its definition (analysis/integrity.py's docstring), by hand."""

import hashlib

import pyarrow as pa
import pytest

from analysis.integrity import samples_sha256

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
