"""What a bench run covers (`BenchConfig`, the pilot protocols it uses) and its progress
lines; every section takes these, so they sit apart from the sections."""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SYSTEMS: tuple[str, ...] = ("loader2d-v1", "forwarder830-v1")
PROTOCOLS_DIR = Path(__file__).resolve().parents[2] / "protocols"
PILOTS: Mapping[str, str] = {
    "loader2d-v1": "pilot-loader.toml",
    "forwarder830-v1": "pilot-forwarder.toml",
}
PILOT_PARTICIPANTS = 12  # the budget's pilot: 12 simulated participants per system


@dataclass(frozen=True, kw_only=True)
class BenchConfig:
    """What to run and for how long (simulated seconds unless said otherwise)."""

    systems: tuple[str, ...] = SYSTEMS
    modes: tuple[str, ...] | None = None  # None: every registered mode
    loop_seconds: float = 20.0  # per mode, for raw engine vs closed loop
    repeat: int = 3  # best of N for the loop and raw timings
    record_seconds: float = 60.0  # the recorder on/off and rerun export trial
    record_pairs: int = 6  # recorder on/off pairs of that trial, medians (`recording_cost`)
    record_mode: str = "manual"
    dry_participants: int = 4
    dry_measured_trials: int = 1  # per condition, no practice trial
    dry_time_limit: float = 20.0  # per trial
    dry_jobs: tuple[int, ...] = (1, 2)
    dry_cluster: tuple[int, ...] = (1, 2)  # Dask LocalCluster workers, beside the same jobs
    interactive_seconds: float = 60.0
    interactive_mode: str = "guidance"
    seed: int = 0
    protocols_dir: Path = PROTOCOLS_DIR
    # another checkout (e.g. ``git worktree add /tmp/old REV``) whose dry runs the dry-run
    # section repeats beside this tree's, in CPU time (`dryrun_throughput.against_baseline`)
    baseline: Path | None = None

    def __post_init__(self) -> None:
        if self.repeat < 1 or self.record_pairs < 1:
            raise ValueError("BenchConfig.repeat and record_pairs must be >= 1")
        for name in ("loop_seconds", "record_seconds", "dry_time_limit", "interactive_seconds"):
            if not getattr(self, name) > 0:
                raise ValueError(f"BenchConfig.{name} must be > 0")
        if self.dry_participants < 1 or not self.dry_jobs:
            raise ValueError("BenchConfig.dry_participants must be >= 1 and dry_jobs non-empty")

    @staticmethod
    def quick() -> BenchConfig:
        """About a minute in all: short loops, a tiny dry run, 10 s interactive per system."""
        return BenchConfig(
            loop_seconds=3.0,
            repeat=1,
            record_seconds=10.0,
            record_pairs=2,
            dry_participants=2,
            dry_time_limit=3.0,
            interactive_seconds=10.0,
        )


class Progress:
    """One line per stage on stderr with the elapsed time (the bench takes minutes)."""

    def __init__(self, total: int, *, enabled: bool = True, stream: Any = None) -> None:
        self.total, self.n, self.enabled = total, 0, enabled
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()

    def step(self, what: str) -> None:
        self.n += 1
        if self.enabled:
            t = time.perf_counter() - self.t0
            print(
                f"[bench {self.n:2d}/{self.total} {t:6.1f} s] {what}", file=self.stream, flush=True
            )
