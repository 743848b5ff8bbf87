"""`atvs bench`: how fast the platform runs on this machine, measured side by side in one run.

Sections (each a key of the JSON; the table prints them in this order)::

    machine        CPU count, Python and library versions, date, load average
    loop           per system and shared-control mode, from the same seeded trial:
                     raw engine  space.step (pymunk) / mj_step(nstep) (MuJoCo) replayed from
                                 the states the closed loop was in at every control period
                                 (restored untimed), so contacts and solver load match
                     closed loop Loop with PIDs, motors, IK, the mode, a simulated
                                 operator and the recorder, per simulated second: real-time
                                 factor, ratio to the raw engine, cost by loop phase
    recording      the same trial with the recorder on and off, the parquet conversion at
                   the end, and the rerun export (`replay.build_recording`) of the trial
    dry_run        `dryrun.dry_run` on a small copy of each pilot protocol with 1 and 2
                   jobs and on a Dask cluster of 1 and 2 local workers: trials/min,
                   simulated s per wall s, CPU s per simulated s, speed-up, Dask's
                   overhead at equal workers; an estimate of the whole pilot study from
                   the pool's throughput; with ``--baseline OLD_TREE`` each pilot copy
                   also on the old tree, in turns, and CPU per simulated s new / old
    interactive    the participant path (`runner.run_session`, `PygameDisplay` under
                   SDL_VIDEODRIVER=dummy, `RealTimeClock`): frame-time percentiles,
                   real-time drift, late steps, input-to-actuator latency (a step on a
                   stick axis at a known control step), guidance handed over every period
    interactive_lsl  the same trial with the protocol's LSL outlets on ([streams]) and a
                   recorder process connected (`lsl_consumer`): the same numbers, shown
                   beside the run without, and how many samples the recorder received
    automation     per system, one autonomous work cycle of the pilot condition: cycle
                   time, its lower bound (the time-optimal joint-space moves under the
                   same limits, obstacles ignored) and their ratio, residual swing at
                   release, wall time per re-plan (p99 against one control period)
    budget         each goal of the performance budget: met / missed with the value

Timings are best of ``repeat`` where a run is cheap; the recorder's overhead is the
median of ``record_pairs`` on/off pairs' own shares, in CPU time (`recording_cost`);
machines are shared, so compare numbers from one run, not across runs. Nothing here
asserts speed: the tests check the measurement logic on tiny configurations.

One module per section, plus the shared ones, each named for what it measures or holds
(not after the module it measures): `config` (what to run, progress lines), `measure`
(percentiles, drift, reaction step), `engine` (raw engine vs closed loop), `closed_loop`
(a pilot trial, the loop section), `recording_cost`, `pilot_copies` (reduced protocol
copies), `dryrun_throughput`, `interactive`, `lsl_consumer` (a stand-in recorder),
`host` (the ``machine`` key), `trees` (another checkout in a child interpreter),
`budget`, `automation` (the cycle against its bound), `output` (text and JSON), `run`
(`run_bench` and the ``atvs bench`` command).
"""

from atvs_study.bench.config import BenchConfig
from atvs_study.bench.output import format_table, write_json
from atvs_study.bench.run import cli_bench, run_bench

__all__ = ["BenchConfig", "cli_bench", "format_table", "run_bench", "write_json"]
