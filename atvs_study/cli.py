"""The `atvs` command: one entry point for running, dry-running, replaying and analysing studies.

Sub-commands are thin: each parses its arguments and calls one function of the package
that does the work. A `UserError` anywhere becomes one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from importlib import import_module
from typing import TYPE_CHECKING, NoReturn

from atvs_study.cluster import add_cluster_arguments
from atvs_study.errors import UserError

if TYPE_CHECKING:
    from atvs_study.cli_run import CollaboratorsFor

# Commands whose module owns its arguments (and its --help): `atvs NAME ...` hands the
# rest of the command line to ``module:main``.
DELEGATED = {
    "analyze": ("analysis.cli:main", "statistics and a report from recorded data"),
    "power": ("atvs_study.power_cli:main", "participants needed: power of the primary tests"),
}


def _delegate(name: str, argv: Sequence[str]) -> int:
    module, function = DELEGATED[name][0].split(":")
    return int(getattr(import_module(module), function)(list(argv)))


# Handlers import their module only when called, so `atvs --help` stays instant and
# rerun, MuJoCo or pygame load only for the commands that need them.
def _lazy(target: str) -> Callable[[argparse.Namespace], int]:
    """A handler for ``"module:function"``, imported on first call."""

    def handler(args: argparse.Namespace) -> int:
        module, name = target.split(":")
        return getattr(import_module(module), name)(args)

    return handler


_run = _lazy("atvs_study.cli_run:cli_run")
_dry_run = _lazy("atvs_study.dryrun:cli_dry_run")
_sweep = _lazy("atvs_study.sweep:cli_sweep")
_validate = _lazy("atvs_study.protocol:cli_validate")
_replay = _lazy("atvs_study.replay:cli_replay")
_bench = _lazy("atvs_study.bench:cli_bench")
_modes = _lazy("atvs_study.modes.listing:main")
_operator_card = _lazy("atvs_study.operator_card.card:cli_operator_card")


def _add_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a participant session from a protocol file")
    p.add_argument("protocol", help="the study's protocol file (.toml)")
    p.add_argument("--participant", required=True, help="participant id, e.g. P07")
    p.add_argument("--session", default="s1", help="session id (default s1)")
    p.add_argument("--out", default="participants", help="data folder (default participants/)")
    p.add_argument("--resume", action="store_true", help="continue a stopped session")
    p.set_defaults(handler=_run)

    p = sub.add_parser("dry-run", help="run a whole study with simulated operators")
    p.add_argument(
        "protocol",
        nargs="+",
        help="the study's protocol file (.toml); several studies run as one batch, their "
        "sessions in the order given, so the workers go on with the next study's sessions",
    )
    p.add_argument(
        "--participants", type=int, default=12, help="simulated participants (default 12)"
    )
    p.add_argument(
        "--jobs", type=int, default=1, help="worker processes, one session each (default 1)"
    )
    p.add_argument(
        "--seed", type=int, default=0, help="population seed: same seed, same data (default 0)"
    )
    p.add_argument("--out", default="participants", help="data folder (default participants/)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted dry run")
    p.add_argument(
        "--rerun",
        action="store_true",
        help="also write each trial's trial.rrd (off by default: it costs time per trial; "
        "`atvs replay SESSION --save DIR` makes recordings later)",
    )
    add_cluster_arguments(p)
    p.set_defaults(handler=_dry_run)

    p = sub.add_parser("sweep", help="one dry run per combination of mode parameter values")
    p.add_argument("protocol", help="the study's protocol file (.toml)")
    p.add_argument(
        "--vary",
        action="append",
        required=True,
        metavar="conditions.ID.params.NAME=V1,V2",
        help="values of one condition's mode parameter (repeat for a grid of combinations)",
    )
    p.add_argument(
        "--participants",
        type=int,
        default=12,
        help="simulated participants per variant (default 12)",
    )
    p.add_argument("--jobs", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument(
        "--seed", type=int, default=0, help="population seed, the same for every variant"
    )
    p.add_argument("--out", required=True, help="folder of variants, their data, table, plot")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    add_cluster_arguments(p)
    p.set_defaults(handler=_sweep)

    p = sub.add_parser("replay", help="replay a trial or session in rerun")
    p.add_argument("trial", help="a trial folder or a session folder")
    p.add_argument("--save", help="write the recording to this .rrd file instead of a viewer")
    p.add_argument("--resimulate", action="store_true", help="re-run from the logged inputs")
    p.add_argument(
        "--video", help="render the trial (2D view with the HUD) to this .mp4 file instead"
    )
    p.set_defaults(handler=_replay)

    for name, (_, text) in DELEGATED.items():  # listed here, parsed by their module
        p = sub.add_parser(name, help=text, add_help=False)
        p.add_argument("arguments", nargs=argparse.REMAINDER, help=f"see `atvs {name} --help`")
        p.set_defaults(handler=lambda args, name=name: _delegate(name, args.arguments))

    p = sub.add_parser("validate", help="check a protocol file")
    p.add_argument("protocol")
    p.set_defaults(handler=_validate)

    p = sub.add_parser("modes", help="list the shared-control modes and their parameters")
    p.set_defaults(handler=_modes)

    p = sub.add_parser(
        "operator-card",
        help="the simulated operator on standard probes beside published human ranges",
    )
    p.add_argument(
        "--out", default="operator-card", help="folder of the page (default operator-card/)"
    )
    p.add_argument("--participants", type=int, default=12, help="simulated people (default 12)")
    p.add_argument("--seed", type=int, default=0, help="population seed (default 0)")
    p.set_defaults(handler=_operator_card)

    p = sub.add_parser("bench", help="measure engine, loop, recorder and dry-run speed")
    p.add_argument("--json", help="also write the results to this JSON file")
    p.add_argument("--quick", action="store_true", help="a short run (about a minute)")
    p.add_argument(
        "--only",
        metavar="SECTION",
        help="run one section: loop, recording, automation, dry_run, interactive, actuation",
    )
    p.add_argument(
        "--baseline",
        metavar="OLD_TREE",
        help="also dry-run each pilot copy on this checkout (PYTHONPATH=OLD_TREE), one job, "
        "taking turns with this tree, and print this tree's CPU per simulated second over "
        "the old one's; applies to the dry-run section only (with --only dry_run: minutes)",
    )
    p.set_defaults(handler=_bench)


class _OneLineParser(argparse.ArgumentParser):
    """Bad arguments get one line (what is wrong, where the help is) and exit 2, like
    every other bad input, instead of argparse's usage block."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} — see `{self.prog} --help`\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog="atvs", description="ATVS study platform: shared control of hydraulic cranes."
    )
    sub = parser.add_subparsers(
        dest="command", metavar="COMMAND", required=True, parser_class=_OneLineParser
    )
    _add_commands(sub)
    return parser


def _choose_gl_backend() -> None:
    """Let MuJoCo render offscreen through EGL where the library is there.

    MuJoCo reads ``MUJOCO_GL`` once, when it is first imported, and without it (and
    without an X display) it cannot render at all; with ``egl`` but no libEGL its import
    fails. So pick EGL only when the library can be found, and never override a choice.
    """
    import ctypes.util
    import os

    if "MUJOCO_GL" not in os.environ and ctypes.util.find_library("EGL"):
        os.environ["MUJOCO_GL"] = "egl"


def main(
    argv: Sequence[str] | None = None, *, run_collaborators: CollaboratorsFor | None = None
) -> int:
    """The command line. ``run_collaborators`` gives ``atvs run`` its operator, display,
    clock … instead of the participant window and devices (tests, demos)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] and argv[0] in DELEGATED:
        return _delegate(argv[0], argv[1:])
    args = build_parser().parse_args(argv)
    if args.command in ("run", "bench"):  # the commands that open the participant window
        _choose_gl_backend()
    handler = args.handler
    if args.command == "run" and run_collaborators is not None:
        from atvs_study.cli_run import cli_run

        def handler(run_args: argparse.Namespace) -> int:
            return cli_run(run_args, run_collaborators)

    try:
        return int(handler(args))
    except UserError as err:
        for line in err.lines():  # one line per error (`UserErrors`: several)
            print(f"atvs {args.command}: {line}", file=sys.stderr)
        return err.exit_code
    except BrokenPipeError:  # e.g. `atvs modes | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"atvs {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
