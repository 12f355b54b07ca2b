"""Helpers shared by the ``ripf-nav`` subcommands: usage errors, method lists, output streams."""

from __future__ import annotations

import argparse
import sys
from typing import List, TextIO

from ripf_nav.core.params import METHODS


class UsageError(ValueError):
    """Bad command-line input (exit code 2)."""


def parse_methods(text: str) -> List[str]:
    """Parse ``ri-apf``, ``tapf,ri-apf`` or ``all`` into a list of method names."""
    if text.strip() == 'all':
        return list(METHODS)
    methods = [m.strip() for m in text.split(',') if m.strip()]
    for method in methods:
        if method not in METHODS:
            raise UsageError(f'--method {method!r}: must be one of {", ".join(METHODS)} or all')
    if not methods:
        raise UsageError('--method: empty')
    return methods


def human_stream(args: argparse.Namespace) -> TextIO:
    """Return where human-readable text goes: stderr when ``--json`` is given, else stdout."""
    return sys.stderr if getattr(args, 'json', False) else sys.stdout


def add_common_options(parser: argparse.ArgumentParser, default_scenario: str) -> None:
    """Add ``--scenario``, ``--method``, ``--params``, ``--set`` and ``--json``."""
    parser.add_argument('--scenario', default=default_scenario,
                        help='shipped scenario name or path to a scenario YAML '
                        f'(default: {default_scenario})')
    parser.add_argument('--method', default='ri-apf',
                        help='one method, a comma-separated list, or all (default: ri-apf)')
    parser.add_argument('--params', metavar='FILE',
                        help='planner parameter file (ripf_planner: ros__parameters:)')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='override one parameter (YAML value); repeatable')
    parser.add_argument('--json', action='store_true', help='print one JSON document')
