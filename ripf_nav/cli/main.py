"""
``ripf-nav``: command-line entry point (subcommands return an exit code).

Exit codes: 0 ok; 1 the run failed its check; 2 bad input with a one-line reason.
With ``--json`` one JSON document goes to stdout and human text to stderr.
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Optional, Sequence

from ripf_nav import __version__
from ripf_nav.cli import bag, bench, demo, plan, replay, sweep
from ripf_nav.cli.common import UsageError
from ripf_nav.core.schema import ParameterError
from ripf_nav.core.simulation.scenarios import ScenarioError


def build_parser() -> argparse.ArgumentParser:
    """Build the ``ripf-nav`` argument parser."""
    parser = argparse.ArgumentParser(prog='ripf-nav', description=__doc__.strip().splitlines()[0])
    parser.add_argument('--version', action='version', version=f'ripf-nav {__version__}')
    sub = parser.add_subparsers(dest='command', required=True, metavar='SUBCOMMAND')
    plan.add_parser(sub)
    demo.add_parser(sub)
    bag.add_bag_subcommands(sub)
    bench.add_bench_subcommands(sub)
    replay.add_parser(sub)
    sweep.add_parser(sub)
    return parser


HANDLED_ERRORS = (ScenarioError, ParameterError, UsageError)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the ``ripf-nav`` console script; return its exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Callable[[argparse.Namespace], int] = args.handler
    try:
        return handler(args)
    except HANDLED_ERRORS as error:
        print(f'ripf-nav {args.command}: error: {error}', file=sys.stderr)
        return 2


def console_main() -> None:
    """Exit with :func:`main`'s code (the ``console_scripts`` wrapper)."""
    sys.exit(main())
