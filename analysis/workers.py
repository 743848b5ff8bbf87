"""The report's worker processes: one pool for every independent piece of ``atvs analyze``.

A report is a chain of stages whose items do not depend on each other: the trials'
metrics, the metrics' comparisons, the simulated studies of the error-rate check and the
figures. `Workers` runs a stage's items in ``jobs`` processes (this process alone when
``jobs`` is 1) and gives the results back in the items' order, so what a report says
does not depend on ``jobs``. One pool serves the whole report: starting processes once,
not per stage, and keeping both cores busy in the stages that used to run on one.

Items travel to the workers by pickle and each function given to `Workers.map` must be
a module-level function (or a `functools.partial` of one) of its item alone.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from types import TracebackType
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")

# Chunks handed to each worker per stage: several, so a worker that drew the slow items
# (a mixed-model fit that needs its second optimiser) leaves the other little to wait for.
CHUNKS_PER_WORKER = 8


class Workers:
    """``jobs`` processes as a context manager; `map` keeps the items' order."""

    def __init__(self, jobs: int = 1) -> None:
        if jobs < 1:
            raise ValueError(f"jobs must be at least 1, got {jobs}")
        self.jobs = jobs
        self._pool: Executor | None = None

    def __enter__(self) -> Workers:
        if self.jobs > 1:
            self._pool = ProcessPoolExecutor(max_workers=self.jobs)
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=error is not None)
            self._pool = None

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[R]:
        """``fn`` of every item, in order: lazily here when ``jobs`` is 1 or outside the
        context, else in the pool in a few chunks per worker."""
        if self._pool is None:
            return map(fn, items)
        items = list(items)
        chunk = max(1, len(items) // (CHUNKS_PER_WORKER * self.jobs))
        return self._pool.map(fn, items, chunksize=chunk)


SERIAL = Workers(1)  # the default of the functions that take ``workers``: no processes
