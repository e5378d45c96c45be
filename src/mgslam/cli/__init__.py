"""L8: the ``mgslam`` command. Argument parsing, logging set-up, exit codes — nothing else.

Each subcommand lives in its own module exposing ``register(subparsers)``, which adds a parser
whose ``handler`` default is called with the parsed namespace and returns an exit code.
This is the one place that turns :class:`~mgslam.errors.MgslamError` into one line on stderr and
exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from mgslam import __version__
from mgslam.errors import MgslamError
from mgslam.io.output_folder import WRITE_FAILURES

#: Subcommand modules, in the order ``mgslam --help`` lists them.
COMMAND_MODULES = (
    "mgslam.cli.run",
    "mgslam.cli.complete",
    "mgslam.cli.build_info",
    "mgslam.cli.mesh",
    "mgslam.cli.eval",
    "mgslam.cli.view",
    "mgslam.cli.info",
    "mgslam.cli.synth",
    "mgslam.cli.vocab",
    "mgslam.cli.demo",
)

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mgslam",
        description="RGB-D SLAM with a 3D Gaussian Splatting map, Manhattan structure completion and meshes.",
    )
    parser.add_argument("--version", action="version", version=f"mgslam {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def _configure_logging(verbosity: int) -> None:
    """stderr shows warnings (-v: info, -vv: debug); INFO records still reach a run's log.txt."""
    level = logging.WARNING if verbosity == 0 else logging.INFO if verbosity == 1 else logging.DEBUG
    handler = logging.StreamHandler(sys.stderr)
    handler.setLevel(level)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    root.addHandler(handler)
    root.setLevel(min(level, logging.INFO))


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mgslam`` script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "handler", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    _configure_logging(args.verbose)
    try:
        return int(args.handler(args) or EXIT_OK)
    except MgslamError as exc:
        print(f"mgslam {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:  # a full disk or read-only place met while writing (mgslam run says more)
        if exc.errno not in WRITE_FAILURES or exc.filename is None:
            raise
        print(f"mgslam {args.command}: error: {exc.filename}: {WRITE_FAILURES[exc.errno]}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"mgslam {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
