"""
``ripf-nav bag info|play|reindex|rewrite|digest``: bag tools for machines without rosbag2.

``info BAG [--json]``
    What ``ros2 bag info`` prints, plus the damage a crash leaves (:mod:`ripf_nav.io.bag.info`);
    exit 0 for anything readable, damaged or not.
``play BAG [--rate X] [--topics T ...] [--loop] [--clock [HZ]] [--delay S]
[--wait-for-subscribers [T ...]] [--ros-args ...]``
    Publish the recorded messages with their timing and offered QoS
    (:mod:`ripf_nav.tools.player`); exit 0 at the end of the bag or on SIGINT/SIGTERM.
``reindex BAG [--json]``
    Rebuild the summary, footer and ``metadata.yaml`` of a bag whose recorder was killed,
    keeping the damaged file as ``*.mcap.orig`` (:mod:`ripf_nav.io.bag.reindex`).
``rewrite BAG OUT [--chunk-size BYTES] [--json]``
    Copy a bag (what a damaged one holds) into the new directory ``OUT``: zstd chunks, a
    rebuilt ``metadata.yaml``, every message's bytes and times as they were
    (:func:`ripf_nav.io.bag.reindex.rewrite`).
``digest BAG [--out FILE]``
    One line per message in log-time order, ``topic<TAB>log time [ns]<TAB>SHA-256 of the CDR
    bytes``, after a ``#`` header line: what a rewrite of the bag must keep (``bags/digests/``).
    ``FILE`` ending in ``.xz`` is written xz-compressed; stdout without ``--out``.

Exit codes: 0 ok; 1 a repaired file failed its read-back check; 2 bad input (a missing bag, not
MCAP, a bad argument) with a one-line reason on stderr. With ``--json`` one JSON document goes
to stdout and human text to stderr. rclpy is imported by ``play`` only.
"""

from __future__ import annotations

import argparse
import json
import sys

from ripf_nav.cli.common import human_stream


def _fail(command: str, reason: str) -> int:
    print(f'ripf-nav bag {command}: error: {reason}', file=sys.stderr)
    return 2


def command_info(args: argparse.Namespace) -> int:
    """``bag info``: describe a bag (damaged ones included)."""
    from ripf_nav.io.bag.info import bag_info, format_info
    from ripf_nav.io.bag.reader import BagReadError
    try:
        report = bag_info(args.bag)
    except (BagReadError, OSError) as err:
        return _fail('info', _one_line(err))
    print(format_info(report), file=human_stream(args))
    if args.json:
        json.dump(report, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0


def command_reindex(args: argparse.Namespace) -> int:
    """``bag reindex``: repair a bag whose writer was killed."""
    from ripf_nav.io.bag.reader import BagReadError
    from ripf_nav.io.bag.reindex import ReindexCheckError, reindex
    try:
        report = reindex(args.bag)
    except (BagReadError, OSError) as err:
        return _fail('reindex', _one_line(err))
    except ReindexCheckError as err:
        print(f'ripf-nav bag reindex: check failed: {_one_line(err)}', file=sys.stderr)
        return 1
    out = human_stream(args)
    if not report['changed']:
        print(f"{report['bag']}: intact ({report['messages']} messages); nothing to do",
              file=out)
    else:
        for damage in report['damage']:
            print(f"found {damage['file']}: {damage['kind']}: {damage['detail']}", file=out)
        for entry in report['files']:
            if entry['action'] == 'rewritten':
                print(f"{entry['path']}: rewritten with summary and footer, "
                      f"{entry['messages']} messages (damaged original kept as "
                      f"{entry['backup']})", file=out)
        print('metadata.yaml: rebuilt' + (f" (old one kept as {report['metadata_backup']})"
                                          if report['metadata_backup'] else ''), file=out)
        for topic in report['topics']:
            print(f"  {topic['name']} [{topic['type']}]: {topic['count']}", file=out)
    if args.json:
        json.dump(report, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0


def command_rewrite(args: argparse.Namespace) -> int:
    """``bag rewrite``: copy a bag into a new directory with zstd chunks."""
    from ripf_nav.io.bag.reader import BagReadError
    from ripf_nav.io.bag.reindex import ReindexCheckError, rewrite
    try:
        report = rewrite(args.bag, args.out, args.chunk_size)
    except (BagReadError, OSError) as err:       # BagExistsError is an OSError
        return _fail('rewrite', _one_line(err))
    except ReindexCheckError as err:
        print(f'ripf-nav bag rewrite: check failed: {_one_line(err)}', file=sys.stderr)
        return 1
    out = human_stream(args)
    for damage in report['damage']:
        print(f"found {damage['file']}: {damage['kind']}: {damage['detail']}", file=out)
    print(f"{report['out']}: {report['messages']} messages in "
          f"{', '.join(f['path'] for f in report['files'])}", file=out)
    if args.json:
        json.dump(report, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return 0


def command_play(args: argparse.Namespace) -> int:
    """``bag play``: publish the bag over ROS 2."""
    from ripf_nav.io.bag.reader import BagReader, BagReadError
    if not args.rate > 0:
        return _fail('play', f'--rate {args.rate:g}: must be > 0')
    if args.delay < 0:
        return _fail('play', f'--delay {args.delay:g}: must not be negative')
    if args.clock is not None and not args.clock > 0:
        return _fail('play', f'--clock {args.clock:g}: the rate must be > 0')
    try:
        reader = BagReader(args.bag)
        names = {c.topic for c in reader.connections}
    except (BagReadError, OSError) as err:
        return _fail('play', _one_line(err))
    if args.topics:
        missing = sorted({t if t.startswith('/') else '/' + t for t in args.topics} - names)
        if missing:
            return _fail('play', f'--topics: {", ".join(missing)} not in the bag (it has '
                                 f'{", ".join(sorted(names)) or "no topics"})')
    played = ({t if t.startswith('/') else '/' + t for t in args.topics} if args.topics
              else names) | ({'/clock'} if args.clock else set())
    not_played = sorted({t if t.startswith('/') else '/' + t
                         for t in args.wait_for_subscribers or ()} - played)
    if not_played:
        return _fail('play', f'--wait-for-subscribers: {", ".join(not_played)} is not played')
    from ripf_nav.tools.player import play
    return play(reader, rate=args.rate, topics=args.topics or None, loop=args.loop,
                clock_hz=args.clock or 0.0, delay=args.delay,
                wait_for=args.wait_for_subscribers, ros_args=args.ros_args)


def command_digest(args: argparse.Namespace) -> int:
    """``bag digest``: a line per message (topic, log time, SHA-256 of its bytes)."""
    import hashlib
    import lzma
    from ripf_nav.io.bag.reader import BagReader, BagReadError
    try:
        lines = [DIGEST_HEADER] + [
            f'{m.connection.topic}\t{m.log_time}\t{hashlib.sha256(m.data).hexdigest()}\n'
            for m in BagReader(args.bag).messages()]
    except (BagReadError, OSError, ValueError) as err:     # McapError is a ValueError
        return _fail('digest', _one_line(err))
    if args.out is None:
        sys.stdout.writelines(lines)
    elif args.out.endswith('.xz'):
        with lzma.open(args.out, 'wt', encoding='utf-8', preset=9 | lzma.PRESET_EXTREME) as out:
            out.writelines(lines)
    else:
        with open(args.out, 'w', encoding='utf-8') as out:
            out.writelines(lines)
    return 0


#: The first line of a ``bag digest``.
DIGEST_HEADER = '# topic\tlog_time_ns\tsha256 of the serialized message\n'


def _one_line(err: Exception) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def add_bag_subcommands(subparsers) -> argparse.ArgumentParser:
    """
    Register ``bag`` with its ``info``, ``play``, ``reindex``, ``rewrite`` and ``digest``.

    Parameters
    ----------
    subparsers
        ``parser.add_subparsers(...)`` of the ``ripf-nav`` parser.

    Returns
    -------
    argparse.ArgumentParser
        The ``bag`` parser. Each leaf sets ``handler`` (returns an exit code).

    """
    bag = subparsers.add_parser('bag', help='inspect, play and repair rosbag2 (MCAP) bags',
                                description='Bag tools for machines without rosbag2: info, '
                                'play, reindex, rewrite, digest (rosbag2 directories over MCAP).')
    sub = bag.add_subparsers(dest='bag_command', required=True, metavar='BAG_COMMAND')

    info = sub.add_parser('info', help='duration, topics, counts, rates, QoS and damage')
    info.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    info.add_argument('--json', action='store_true', help='print one JSON document')
    info.set_defaults(handler=command_info)

    play = sub.add_parser('play', help='publish the recorded messages with their timing')
    play.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    play.add_argument('--rate', type=float, default=1.0,
                      help='playback speed factor (default 1.0)')
    play.add_argument('--topics', nargs='+', metavar='TOPIC',
                      help='play only these topics (default: all)')
    play.add_argument('--loop', action='store_true', help='start over at the end')
    play.add_argument('--clock', type=float, nargs='?', const=100.0, default=None,
                      metavar='HZ', help='publish /clock with the recorded time '
                      '(default rate 100 Hz); a recorded /clock is then not played')
    play.add_argument('--delay', type=float, default=0.5, metavar='S',
                      help='wait after creating the publishers, for discovery to match '
                      'subscribers, before the first message [s] (default 0.5)')
    play.add_argument('--wait-for-subscribers', nargs='*', default=None, metavar='TOPIC',
                      help='before playing, wait until these topics (none named: every '
                      'played topic) have a subscriber, then --delay (gives up after 30 s)')
    play.add_argument('--ros-args', nargs=argparse.REMAINDER, default=None, dest='ros_args',
                      help='ROS arguments for the player node (remapping, namespace, ...); '
                      'must come last')
    play.set_defaults(handler=command_play)

    reindex = sub.add_parser('reindex', help='rebuild summary, footer and metadata.yaml of '
                             'a bag whose recorder was killed')
    reindex.add_argument('bag', metavar='BAG', help='bag directory')
    reindex.add_argument('--json', action='store_true', help='print one JSON document')
    reindex.set_defaults(handler=command_reindex)

    rewrite = sub.add_parser('rewrite', help='copy a bag into a new directory (zstd chunks)')
    rewrite.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    rewrite.add_argument('out', metavar='OUT', help='bag directory to create')
    rewrite.add_argument('--chunk-size', type=int, default=1 << 20, metavar='BYTES',
                         help='uncompressed bytes per chunk (default 1 MiB, as mcap)')
    rewrite.add_argument('--json', action='store_true', help='print one JSON document')
    rewrite.set_defaults(handler=command_rewrite)

    digest = sub.add_parser('digest', help='topic, log time and SHA-256 of every message')
    digest.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    digest.add_argument('--out', metavar='FILE', help='write here (.xz: compressed) instead of '
                        'stdout')
    digest.set_defaults(handler=command_digest)
    return bag
