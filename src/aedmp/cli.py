"""Command-line interface: ``aedmp <subcommand> ...``.

Adding a subcommand takes one function and one registration: write
``def add_NAME(subparsers)`` that creates its parser with ``subparsers.add_parser`` and
sets ``handler=`` (a callable ``(args) -> int`` exit status) with ``set_defaults``, then
append it to :data:`SUBCOMMANDS`.

Exit status: 0 on success, 2 on bad input (unparsable files, missing files) as well as
on usage errors (argparse's convention); the message goes to stderr and no partial
output is left behind.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from aedmp.atomic import atomic_path
from aedmp.data.errors import ParseError

EXIT_OK = 0
EXIT_BAD_INPUT = 2


def _format_row(values) -> str:
    # repr() is the shortest text that reads back as the same float64, so the CSV
    # carries the AMC numbers unchanged (4.40047 stays "4.40047").
    return ",".join(map(repr, values))


def run_convert(args: argparse.Namespace) -> int:
    """Write one AMC trial as CSV: header = channel names, one row per frame, file units."""
    # Imported here so that `aedmp --help` does not pay for numpy.
    from aedmp.data.amc import parse_amc
    from aedmp.data.asf import parse_asf

    skeleton = parse_asf(args.asf)
    motion = parse_amc(args.amc, skeleton)
    with atomic_path(args.output) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as handle:
            handle.write(",".join(motion.channels) + "\n")
            for row in motion.frames.tolist():
                handle.write(_format_row(row) + "\n")
    return EXIT_OK


def add_convert(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "convert",
        help="convert an AMC trial to CSV (one row per frame, one column per channel)",
        description="Parse TRIAL.amc against its subject's ASF and write the frames as CSV: "
        "a header of channel names (bone.dof, in the AMC's order) and one row per frame, "
        "values in file units (degrees for angles, ASF length units for root.tx/ty/tz).",
    )
    parser.add_argument("amc", metavar="TRIAL.amc", help="AMC motion file")
    parser.add_argument("--asf", required=True, metavar="SUBJECT.asf", help="the subject's ASF skeleton file")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.csv", help="CSV file to write (atomically)")
    parser.set_defaults(handler=run_convert)


#: Registration of subcommands: each adds its parser and sets ``handler``.
SUBCOMMANDS: list[Callable[[argparse._SubParsersAction], None]] = [add_convert]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="aedmp", description="AE-DMP reproduction on CMU mocap")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add_subcommand in SUBCOMMANDS:
        add_subcommand(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except ParseError as exc:
        print(f"aedmp {args.command}: error: {exc}", file=sys.stderr)
    except OSError as exc:
        # Missing/unreadable input or unwritable output; strerror plus the file name.
        name = f": {exc.filename}" if exc.filename else ""
        print(f"aedmp {args.command}: error: {exc.strerror or exc}{name}", file=sys.stderr)
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
