"""`LoaderScenario`: what a loader trial starts from."""

from __future__ import annotations

from dataclasses import dataclass

from sims.loader2d.dimensions import HOIST_RANGE, POLE_HALF_WIDTH, STORE_CENTER, STORE_HALF_WIDTH


@dataclass(frozen=True, kw_only=True)
class LoaderScenario:
    """What a trial starts from: logs stacked in the start store, the crane above it.

    Log lengths and radii are drawn uniformly from the given ranges; ``jitter`` (m) is the
    largest horizontal offset of a log from the store centre. The grapple starts open at
    ``hook_height`` above the start store, ``hook_offset`` (m) off its centre.
    """

    n_logs: int = 3
    log_length: tuple[float, float] = (3.0, 3.5)
    log_radius: tuple[float, float] = (0.12, 0.16)
    jitter: float = 0.15
    start: str = "store_a"
    target: str = "store_b"
    hook_height: float = 3.0
    hook_offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("start", "target"):
            if getattr(self, name) not in STORE_CENTER:
                raise ValueError(
                    f"LoaderScenario.{name} must be one of {sorted(STORE_CENTER)}, "
                    f"got {getattr(self, name)!r}"
                )
        if self.start == self.target:
            raise ValueError("LoaderScenario.start and .target must be different stores")
        if not 0 <= self.n_logs <= 6:
            raise ValueError(f"LoaderScenario.n_logs must be 0..6, got {self.n_logs}")
        lo, hi = self.log_length
        if not 0.5 <= lo <= hi <= 2 * (STORE_HALF_WIDTH - POLE_HALF_WIDTH) - 0.1:
            raise ValueError(f"LoaderScenario.log_length must fit the store, got {lo, hi}")
        lo, hi = self.log_radius
        if not 0.05 <= lo <= hi <= 0.2:
            raise ValueError(f"LoaderScenario.log_radius must be in 0.05..0.2 m, got {lo, hi}")
        if not HOIST_RANGE[0] <= self.hook_height <= HOIST_RANGE[1]:
            raise ValueError(f"LoaderScenario.hook_height must be within {HOIST_RANGE}")
