"""``atvs analyze DATA_DIR --report OUT_DIR``: the entry point the ``atvs`` CLI calls.

Bad input gets one line on stderr naming the path and the fix, and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from analysis.errorrates import DEFAULT_SIMULATIONS
from analysis.load import DataError
from atvs_study.data_layout import UserError, writable_folder  # the layout's own error


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="atvs analyze",
        description="Metrics, statistics and an HTML report of a recorded study.",
    )
    p.add_argument("data_dir", type=Path, help="study folder, e.g. participants/pilot-loader")
    p.add_argument(
        "--report", type=Path, default=Path("report"), help="output folder (default: report)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap CIs (default 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--protocol",
        type=Path,
        help="protocol whose [analysis] table to use (default: the copy in each session)",
    )
    p.add_argument(
        "--plan",
        action="store_true",
        help="print the analysis plan as text (for a pre-registration) and stop; no data read "
        "but the protocol",
    )
    p.add_argument(
        "--xdf",
        type=Path,
        action="append",
        default=[],
        metavar="FILE",
        help="an XDF recording (LabRecorder) of the sessions to import: its other streams are "
        "cut into the trials by the study's markers (also every .xdf in a session's xdf/ "
        "folder); repeatable",
    )
    p.add_argument(
        "--check-error-rates",
        type=int,
        nargs="?",
        const=DEFAULT_SIMULATIONS,
        default=0,
        metavar="N",
        help="simulate N studies of the data's design (default "
        f"{DEFAULT_SIMULATIONS}) with no effect and at the observed effect, and report the "
        "primary tests' false-positive rate and power",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="worker processes for the trials' metrics, the comparisons, --check-error-rates "
        "and the figures (default 1; the report does not depend on it)",
    )
    return p


def _fail(message: str) -> int:
    print(f"atvs analyze: {message}", file=sys.stderr)
    return 2


def print_plan(data_dir: Path, protocol: Path | None) -> int:
    """``--plan``: the declared analysis of the protocol (or of the data's protocol copy)."""
    from analysis.layout import PROTOCOL_COPY, SESSION_FILE
    from analysis.plan import PlanError, describe, plan_of_protocol

    if protocol is None:
        if data_dir.is_file() and data_dir.suffix == ".toml":
            protocol = data_dir
        else:
            found = sorted(p.parent / PROTOCOL_COPY for p in data_dir.rglob(SESSION_FILE))
            protocol = next((p for p in found if p.is_file()), None)
            if protocol is None:
                return _fail(f"{data_dir}: no protocol found; pass --protocol FILE")
    try:
        plan, study = plan_of_protocol(protocol)
    except PlanError as exc:
        return _fail(str(exc))
    print(describe(plan, plan.modes, study=study))
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse has printed its usage line
        return int(exc.code or 0)
    data_dir: Path = args.data_dir
    out: Path = args.report
    if args.plan:
        return print_plan(data_dir, args.protocol)
    if args.check_error_rates < 0:
        return _fail(f"--check-error-rates {args.check_error_rates}: must be a positive count")
    if args.jobs < 1:
        return _fail(f"--jobs {args.jobs}: must be at least 1")
    for xdf in args.xdf:
        if not xdf.is_file():
            return _fail(f"--xdf {xdf}: no such file; give a LabRecorder .xdf file")
    if args.protocol is not None and not args.protocol.is_file():
        return _fail(f"{args.protocol}: no such protocol file; check --protocol")
    if out.resolve() == data_dir.resolve() or data_dir.resolve() in out.resolve().parents:
        print(
            f"atvs analyze: {out}: the report folder is inside the data folder {data_dir}; "
            "choose --report outside it so recorded data is never touched",
            file=sys.stderr,
        )
        return 2
    try:
        writable_folder(out, where="--report")
    except UserError as err:
        return _fail(str(err))
    from analysis.report import make_report  # heavy imports only when there is work

    try:
        index = make_report(
            data_dir,
            out,
            seed=args.seed,
            progress=not args.no_progress and sys.stderr.isatty(),
            protocol=args.protocol,
            error_rate_sims=args.check_error_rates,
            xdf=tuple(args.xdf),
            jobs=args.jobs,
        )
    except DataError as exc:
        return _fail(str(exc))
    rates = out / "error_rates.csv"
    if rates.is_file():
        _print_rates(rates)
    print(f"report: {index}")
    return 0


def _print_rates(path: Path) -> None:
    import pandas as pd

    for r in pd.read_csv(path).itertuples(index=False):
        print(
            f"{r.study} {r.metric}: false-positive rate {r.false_positive_rate:.1%} per "
            f"contrast (95 % MC {r.fp_ci_low:.1%}–{r.fp_ci_high:.1%}, nominal {r.alpha:.0%}), "
            f"family-wise {r.familywise_rate:.1%}; {r.simulated_studies} simulated studies"
        )


if __name__ == "__main__":
    raise SystemExit(main())
