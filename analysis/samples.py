"""A trial's samples file (parquet, else the crash-safe Arrow stream), read and checked."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.ipc
import pyarrow.parquet as pq

from analysis.integrity import CHECKSUM_KEY, samples_sha256
from analysis.layout import SAMPLES_PARQUET, SAMPLES_STREAM
from analysis.problems import DamagedData, Problem, _short


def read_samples(trial_dir: Path, *, expected_rows: int | None = None) -> pd.DataFrame | None:
    """The samples of one trial folder: the parquet file, else the crash-safe stream.

    Checked as they are read: they decode, have a numeric ``t`` that is finite and never
    goes back, a ``step`` column of 0, 1, 2, … (rows duplicated or shuffled break it),
    ``expected_rows`` rows when given, and the recorder's checksum when the file has one.
    Raises `DamagedData` otherwise; returns ``None`` when there are no samples on disk.
    """
    parquet = trial_dir / SAMPLES_PARQUET
    stream = trial_dir / SAMPLES_STREAM
    try:
        if parquet.is_file():
            table, where = pq.read_table(parquet), SAMPLES_PARQUET
        elif stream.is_file():
            table, where = _read_stream(stream), SAMPLES_STREAM
            expected_rows = None  # a stream is what was left by a crash: partial by nature
        else:
            return None
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise DamagedData("bad_samples", f"samples cannot be read: {_short(exc)}") from None
    _check_samples(table, where, expected_rows)
    try:
        return table.to_pandas()
    except (pa.ArrowException, ValueError) as exc:
        raise DamagedData("bad_samples", f"{where}: {_short(exc)}") from None


def _check_samples(table: pa.Table, where: str, expected_rows: int | None) -> None:
    names = table.column_names
    if "t" not in names:
        raise DamagedData("bad_samples", f"{where} has no column t (simulated time)")
    n = table.num_rows
    if expected_rows is not None and n != expected_rows:
        raise DamagedData(
            "sample_count",
            f"{where} holds {n} rows, trial.json states {expected_rows}",
        )
    recorded = (table.schema.metadata or {}).get(CHECKSUM_KEY.encode())
    if recorded is not None and recorded.decode("ascii", "replace") != samples_sha256(table):
        raise DamagedData(
            "samples_checksum",
            f"{where} does not match the checksum recorded at trial end (damaged on disk)",
        )
    try:
        t = table.column("t").to_numpy().astype(float)
        step = table.column("step").to_numpy() if "step" in names else None
    except (pa.ArrowException, TypeError, ValueError) as exc:
        raise DamagedData(
            "bad_samples", f"{where}: t or step not numeric ({_short(exc)})"
        ) from None
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise DamagedData("bad_samples", f"{where}: t is not finite and increasing")
    if step is not None and not np.array_equal(step, np.arange(n)):
        raise DamagedData(
            "bad_samples", f"{where}: step is not 0, 1, 2, … (rows duplicated or out of order)"
        )


def _read_stream(path: Path) -> pa.Table:
    """Read an Arrow IPC stream, keeping the batches before a torn tail (a crash)."""
    batches: list[pa.RecordBatch] = []
    with pa.OSFile(str(path), "rb") as source:
        reader = pyarrow.ipc.open_stream(source)
        schema = reader.schema
        try:
            for batch in reader:
                batches.append(batch)
        except (pa.ArrowInvalid, OSError):
            pass  # the writer died mid-batch; the earlier batches are whole
    return pa.Table.from_batches(batches, schema=schema)


def _samples_status(tdir: Path, expected: int | None, problems: list[Problem]) -> str:
    """Which samples file the trial has, after the checks that need no data read."""
    parquet, stream = tdir / SAMPLES_PARQUET, tdir / SAMPLES_STREAM
    if parquet.is_file():
        try:
            with pq.ParquetFile(parquet) as f:
                names, rows = f.schema_arrow.names, f.metadata.num_rows
        except (pa.ArrowException, OSError, ValueError) as exc:
            raise DamagedData("bad_samples", f"{SAMPLES_PARQUET}: {_short(exc)}") from None
        if "t" not in names:
            raise DamagedData("bad_samples", f"{SAMPLES_PARQUET} has no column t")
        if expected is not None and rows != expected:
            raise DamagedData(
                "sample_count", f"{SAMPLES_PARQUET} holds {rows} rows, trial.json states {expected}"
            )
        return "parquet"
    if stream.is_file():
        try:
            with pa.OSFile(str(stream), "rb") as source:
                names = pyarrow.ipc.open_stream(source).schema.names
        except (pa.ArrowException, OSError, ValueError) as exc:
            raise DamagedData("bad_samples", f"{SAMPLES_STREAM}: {_short(exc)}") from None
        if "t" not in names:
            raise DamagedData("bad_samples", f"{SAMPLES_STREAM} has no column t")
        problems.append(
            Problem(
                str(tdir),
                "partial_samples",
                f"no {SAMPLES_PARQUET}; reading the crash-safe {SAMPLES_STREAM} instead",
            )
        )
        return "stream"
    problems.append(Problem(str(tdir), "no_samples", "no samples recorded; sample metrics are NaN"))
    return "missing"
