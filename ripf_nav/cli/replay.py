"""``ripf-nav replay``: a bag's inputs through the planner, offline or live over DDS."""

from __future__ import annotations

import argparse
import json
import sys

from ripf_nav.cli.common import human_stream, UsageError
from ripf_nav.io.config import load_parameter_file, parse_set_options


def positive_float(text: str) -> float:
    """Parse a finite number > 0 (an argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not (value > 0.0 and value < float('inf')):
        raise argparse.ArgumentTypeError(f'{text!r} is not a finite number > 0')
    return value


def command_replay(args: argparse.Namespace) -> int:
    """Replay a bag's inputs through the planner logic; --check fails on any mismatch."""
    from ripf_nav.tools.replay import ReplayError, replay
    overrides = {}
    if args.params:
        overrides.update(load_parameter_file(args.params))
    overrides.update(parse_set_options(args.set))
    if args.live:
        return replay_live(args, overrides)
    if args.duration is not None:
        raise UsageError('--duration is for --live (the offline replay takes the whole bag)')
    try:
        report = replay(args.bag, overrides, namespace=args.namespace)
    except ReplayError as error:
        raise UsageError(str(error)) from None
    out = human_stream(args)
    print(f'{report.bag}: {report.commands_matched}/{report.commands_recorded} recorded '
          f'commands matched ({report.commands_produced} produced), max |diff| linear '
          f"{report.max_abs_diff['linear']:.3g} angular {report.max_abs_diff['angular']:.3g}, "
          f'{report.poses_unanswered} of {report.inputs.get(report.pose_input, 0)} '
          f"{'poses' if report.pose_input == 'pose' else 'odometry messages'} unanswered, "
          f'{report.inputs_reordered} answered with an input on their other side '
          f"-> {'OK' if report.ok else 'MISMATCH'}", file=out)
    for mismatch in report.mismatches:
        print(f'  #{mismatch.index} at t = {mismatch.time_s:.3f} s: expected {mismatch.expected}'
              f', got {mismatch.got}', file=out)
    if not report.ok and report.parameters_defaulted:
        print(f"  the bag's ~/parameters lack {', '.join(report.parameters_defaulted)}: today's "
              'defaults were used; a bag recorded before a parameter existed replays the old '
              'behaviour with --set NAME=VALUE (e.g. goal_approach_limit=false)', file=out)
    if args.json:
        json.dump(report.as_json(), sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 1 if args.check and not report.ok else 0


def replay_live(args: argparse.Namespace, overrides: dict) -> int:
    """``replay --live``: the bag's inputs into a real planner node over DDS."""
    from ripf_nav.tools.live_replay import live_replay
    from ripf_nav.tools.replay import ReplayError
    if args.namespace:
        raise UsageError('--namespace is for the offline replay (--live plays the global names)')
    try:
        report = live_replay(args.bag, rate=args.rate, overrides=overrides,
                             duration=args.duration,
                             log=lambda text: print(f'replay: {text}', file=sys.stderr))
    except ReplayError as error:
        raise UsageError(str(error)) from None
    print(f'{report.bag} (live): {report.commands_matched}/{report.commands_recorded} recorded '
          f'motion commands reproduced ({report.coverage:.1%}; {report.commands_paired} paired, '
          f'{report.commands_live} live commands), max |diff| linear '
          f"{report.max_abs_diff['linear']:.3g} angular {report.max_abs_diff['angular']:.3g} "
          f"-> {'OK' if report.ok else 'MISMATCH'}", file=human_stream(args))
    first = report.first_unmatched
    if first is not None and not report.ok:
        print(f"  #{first['index']} at t = {first['time_s']:.3f} s: expected "
              f"{tuple(first['recorded'])}, got "
              f"{'nothing' if first['live'] is None else tuple(first['live'][1:])}",
              file=human_stream(args))
    if args.json:
        json.dump(report.as_json(), sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 1 if args.check and not report.ok else 0


def add_parser(sub) -> argparse.ArgumentParser:
    """Add ``replay`` to the ``ripf-nav`` subparsers."""
    replay_parser = sub.add_parser('replay', help="feed a bag's recorded inputs through the "
                                   'planner logic and compare the commands')
    replay_parser.add_argument('bag', help='rosbag2 directory (recorded by ripf-nav demo or '
                               'recorder_node)')
    replay_parser.add_argument('--check', action='store_true', help='exit 1 unless every '
                               'recorded command is reproduced within 1e-6')
    replay_parser.add_argument('--params', metavar='FILE', help='parameter file applied over '
                               'the recorded ~/parameters (offline and --live)')
    replay_parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                               help='override one planner parameter; repeatable')
    replay_parser.add_argument('--namespace', default='', help='namespace of the recorded '
                               'planner topics (default: none)')
    replay_parser.add_argument('--live', action='store_true', help='play the inputs into a '
                               'real planner_node over DDS (recorded timing and /clock) instead '
                               'of the offline replay; commands are paired by order in time, '
                               'and --check then needs 90 %% of the recorded motion commands '
                               'reproduced within 1e-6')
    replay_parser.add_argument('--rate', type=positive_float, default=1.0,
                               help='--live: playback speed factor (default 1)')
    replay_parser.add_argument('--duration', type=positive_float, default=None,
                               metavar='SECONDS', help='--live: play only the first SECONDS of '
                               'the bag and compare the commands recorded in them')
    replay_parser.add_argument('--json', action='store_true', help='print one JSON document')
    replay_parser.set_defaults(handler=command_replay)
    return replay_parser
