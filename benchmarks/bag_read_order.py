"""
Log-time order from an intact MCAP file: mcap's own heap against per-chunk windows.

``python -m benchmarks.bag_read_order [BAG ...] [--repeat N] [--json]`` (default: every
reference bag in ``bags/``)

Two ways :class:`ripf_nav.io.bag.reader.BagReader` can hand out the messages of an intact file
in log-time order, both over ``mcap.reader.make_reader(validate_crcs=True)`` and building the
reader's :class:`~ripf_nav.io.bag.model.BagMessage` per message:

``heap``
    ``iter_messages(log_time_order=True)``: mcap keeps chunk indexes and messages in a heap.
``windows``
    one ``iter_messages(log_time_order=False, starting_at=, ending_before=)`` per distinct chunk
    start time, each window sorted (what the reader did up to issue 17); a chunk whose last
    message shares its log time with the next chunk's first is read in both windows.
``spans``
    the same with a window boundary only where no chunk reaches across it (every chunk read
    once; chunks that touch or overlap in time share a window).

Two uses, each timed for both ways in turn (median of ``--repeat``): *replay* (every message of
the topics ``ripf-nav replay`` reads, as ``replay`` reads them) and *play* (``bag play``'s
first-message latency: open the file, get the first message). Each bag is timed as it is
(zstd, 256 KiB chunks) and as the recorder writes it (a zstd chunk per 0.5 s flush: the bag
copied with a flush after each 0.5 s worth of messages, on average, wherever that falls, as the
recorder's timer does; messages that share a log time may then straddle two chunks), so both
layouts are measured in one run.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import statistics
import sys
import tempfile
import time

from mcap.reader import make_reader
from mcap.writer import Writer
from ripf_nav.core.simulation.bench_runs import machine_info
from ripf_nav.io.bag.model import BagMessage, Connection

REPO = Path(__file__).resolve().parents[1]
#: The topics ``ripf_nav.tools.replay.read_events`` asks for (no namespace).
REPLAY_TOPICS = ['/pose', '/goal_pose', '/obstacles', '/scan', '/ripf_planner/parameters',
                 '/diagnostics', '/cmd_vel']
FLUSH_PERIOD_NS = 500_000_000      # the recorder's default flush_period


def _message(connections, schema, channel, record):
    connection = connections.get(channel.id)
    if connection is None:
        connection = connections[channel.id] = Connection(len(connections), channel.topic,
                                                          schema.name if schema else '')
    return BagMessage(connection, record.log_time, record.publish_time, record.sequence,
                      record.data)


def heap(path: Path, topics):
    """Yield BagMessages through mcap's log-time ordered iteration."""
    with open(path, 'rb') as stream:
        connections = {}
        for schema, channel, record in make_reader(stream, validate_crcs=True).iter_messages(
                topics=topics, log_time_order=True):
            yield _message(connections, schema, channel, record)


def _windowed(reader, starts, topics):
    """Yield BagMessages one window [start, next start) at a time, each window sorted."""
    connections = {}
    for start, end in zip(starts, starts[1:] + [None]):
        window = [_message(connections, schema, channel, record)
                  for schema, channel, record in reader.iter_messages(
                      topics=topics, log_time_order=False, starting_at=start,
                      ending_before=end)]
        window.sort(key=lambda m: m.log_time)
        yield from window


def windows(path: Path, topics):
    """Yield BagMessages one window per distinct chunk start time, each window sorted."""
    with open(path, 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        starts = sorted({c.message_start_time for c in reader.get_summary().chunk_indexes})
        yield from _windowed(reader, starts, topics)


def spans(path: Path, topics):
    """Yield BagMessages one window per run of chunks that touch or overlap, each sorted."""
    with open(path, 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        chunks = sorted(reader.get_summary().chunk_indexes, key=lambda c: c.message_start_time)
        starts, reach = [], None
        for chunk in chunks:                  # a boundary that no earlier chunk reaches
            if reach is None or chunk.message_start_time > reach:
                starts.append(chunk.message_start_time)
            reach = max(reach or 0, chunk.message_end_time)
        yield from _windowed(reader, starts, topics)


def recorder_layout(path: Path, out: Path) -> Path:
    """Copy ``path`` with a zstd chunk per FLUSH_PERIOD_NS worth of messages (the recorder's)."""
    with open(path, 'rb') as stream, open(out, 'wb') as target:
        reader = make_reader(stream)
        summary = reader.get_summary()
        stats = summary.statistics
        per_flush = max(1, round(stats.message_count * FLUSH_PERIOD_NS
                                 / max(stats.message_end_time - stats.message_start_time, 1)))
        writer = Writer(target, chunk_size=1 << 30)
        writer.start(profile='ros2', library='benchmarks.bag_read_order')
        schemas = {k: writer.register_schema(s.name, s.encoding, s.data)
                   for k, s in summary.schemas.items()}
        channels = {k: writer.register_channel(c.topic, c.message_encoding,
                                               schemas[c.schema_id], c.metadata)
                    for k, c in summary.channels.items()}
        for count, (_, channel, record) in enumerate(reader.iter_messages(log_time_order=False)):
            if count and count % per_flush == 0:
                writer.flush()
            writer.add_message(channels[channel.id], record.log_time, record.data,
                               record.publish_time, record.sequence)
        writer.finish()
    return out


def _time(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def measure(path: Path, repeat: int) -> dict:
    """Median seconds per way and use, the two ways timed in turn; checks they agree."""
    ways = {'heap': heap, 'windows': windows, 'spans': spans}
    first = {name: [(m.log_time, m.data) for m in way(path, REPLAY_TOPICS)]
             for name, way in ways.items()}
    assert [t for t, _ in first['heap']] == sorted(t for t, _ in first['heap']), path
    assert sorted(first['heap']) == sorted(first['windows']) == sorted(first['spans']), path
    replay = {name: [] for name in ways}
    play = {name: [] for name in ways}
    for _ in range(repeat):
        for name, way in ways.items():
            replay[name].append(_time(lambda: sum(1 for _ in way(path, REPLAY_TOPICS))))
            play[name].append(_time(lambda: next(way(path, None))))
    with open(path, 'rb') as stream:
        chunks = sorted(make_reader(stream).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    touching = sum(a.message_end_time >= b.message_start_time for a, b in zip(chunks, chunks[1:]))
    return {'messages': len(first['heap']), 'chunks': len(chunks), 'touching': touching,
            'replay_s': {k: statistics.median(v) for k, v in replay.items()},
            'play_first_message_s': {k: statistics.median(v) for k, v in play.items()}}


def main(argv=None) -> int:
    """Time both ways on each bag in both layouts; print a table and, with --json, JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('bags', nargs='*', type=Path)
    parser.add_argument('--repeat', type=int, default=15)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    bags = args.bags or sorted(p.parent for p in (REPO / 'bags').glob('*/metadata.yaml'))
    machine_before = machine_info()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for bag in bags:
            (mcap,) = bag.glob('*.mcap') if bag.is_dir() else (bag,)
            layouts = {'as stored': mcap,
                       'recorder (0.5 s chunks)': recorder_layout(mcap, Path(tmp) / mcap.name)}
            for layout, path in layouts.items():
                row = {'bag': bag.name, 'layout': layout, **measure(path, args.repeat)}
                rows.append(row)
                sys.stderr.write(
                    f"{bag.name:26s} {layout:23s} {row['chunks']:3d} chunks "
                    f"({row['touching']:2d} touch the next) {row['messages']:5d} msgs; replay "
                    + ' '.join(f'{k} {v * 1e3:5.0f}' for k, v in row['replay_s'].items())
                    + ' ms; first message ' + ' '.join(
                        f'{k} {v * 1e3:5.1f}' for k, v in row['play_first_message_s'].items())
                    + ' ms\n')
    result = {'benchmark': 'bag_read_order', 'repeat': args.repeat, 'rows': rows,
              'machine_before': machine_before, 'machine_after': machine_info()}
    if args.json:
        print(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
