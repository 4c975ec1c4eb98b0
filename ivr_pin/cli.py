"""The ``ivr-pin`` command line."""

import argparse
import sys
from collections.abc import Sequence

from ivr_pin import __version__
from ivr_pin.errors import IvrPinError


def _fk_table(args: argparse.Namespace) -> int:
    from ivr_pin.fk_table import compute_fk_table, format_fk_table
    from ivr_pin.model import ArmModel

    print(format_fk_table(compute_fk_table(ArmModel(args.urdf))))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ivr-pin`` and its subcommands."""
    parser = argparse.ArgumentParser(
        prog="ivr-pin",
        description="Model-based vision and control for a redundant 4-DOF arm.",
    )
    parser.add_argument("--version", action="version", version=f"ivr-pin {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    fk_table = commands.add_parser(
        "fk-table",
        help="the report's ten poses: q, K(q), Pinocchio's FK, the printed value, the difference",
        description=(
            "Recompute the 2020 report's forward-kinematics table: for each of its ten poses, "
            "the hand-derived K(q), Pinocchio's FK on the URDF, the value the report printed, "
            "and the distance between them."
        ),
    )
    fk_table.add_argument(
        "--urdf", default=None, help="URDF of the arm (default: the bundled urdf/ivr_arm.urdf)"
    )
    fk_table.set_defaults(run=_fk_table)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ivr-pin``; returns the exit status (2 for bad input, as argparse does)."""
    args = build_parser().parse_args(argv)
    try:
        status: int = args.run(args)
    except IvrPinError as error:
        print(f"ivr-pin {args.command}: error: {error}", file=sys.stderr)
        return 2
    return status


if __name__ == "__main__":
    sys.exit(main())
