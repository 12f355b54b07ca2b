"""Shared test helpers: run the console script as a user would; read bags; vary scenarios."""

import math
import os
from pathlib import Path
import struct
import subprocess
import sys

from mcap.exceptions import McapError
from mcap.reader import make_reader, NonSeekingReader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
from ripf_nav.core.simulation.bench_runs import world_variations
from ripf_nav.io.scenarios import load_scenario
from rosbags.rosbag2 import Reader

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def run_cli(*args, env=None, cwd=None, executable=None, timeout=300):
    """
    Run ``ripf-nav ARGS`` (the console script beside this interpreter) and capture output.

    The environment is passed whole (the ROS wheels need their LD_LIBRARY_PATH).
    """
    command = [str(executable or BIN / 'ripf-nav'), *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ, **(env or {})), cwd=cwd)


def messages_on_disk(mcap_path):
    """
    Return the ``[(topic, log_time, data)]`` that mcap's streaming reader finds on disk.

    It reads a (possibly still open) MCAP file up to its end or the first damage: what a flush
    has put on disk.  A file not there yet reads as empty.
    """
    out = []
    try:
        with open(mcap_path, 'rb') as stream:
            try:
                for _, channel, message in NonSeekingReader(stream).iter_messages(
                        log_time_order=False):
                    out.append((channel.topic, message.log_time, message.data))
            # the end of what is written so far (a record cut short: struct.error, as a
            # MessageIndex half on disk when a shutdown test read it on CI)
            except (McapError, EOFError, ValueError, struct.error):
                pass
    except FileNotFoundError:
        pass
    return out


def count_on_disk(mcap_path, topic):
    """How many messages of ``topic`` :func:`messages_on_disk` finds."""
    return sum(1 for name, *_ in messages_on_disk(mcap_path) if name == topic)


def read_with_rosbags(bag, typestore=None):
    """
    Read a bag directory with rosbags' ``Reader`` (it needs ``metadata.yaml`` and a footer).

    Returns ``({topic: Connection}, [(topic, log_time, message)])`` in the reader's order, the
    message as its CDR bytes or, with ``typestore``, deserialised by it.
    """
    with Reader(bag) as reader:
        connections = {c.topic: c for c in reader.connections}
        messages = [(c.topic, t, bytes(raw) if typestore is None
                     else typestore.deserialize_cdr(raw, c.msgtype))
                    for c, t, raw in reader.messages()]
    return connections, messages


def read_with_mcap(path, decode=False):
    """
    Read an MCAP file with mcap's seeking reader (summary and footer needed), chunk CRCs checked.

    Returns ``(summary, [(topic, Message record, decoded)])`` in file order; ``decoded`` is
    mcap_ros2's message with ``decode``, else None.
    """
    with open(path, 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True,
                             decoder_factories=[DecoderFactory()] if decode else [])
        summary = reader.get_summary()
        if decode:
            messages = [(c.topic, m, d) for _, c, m, d in reader.iter_decoded_messages(
                log_time_order=False)]
        else:
            messages = [(c.topic, m, None) for _, c, m in reader.iter_messages(
                log_time_order=False)]
    return summary, messages


def same(a, b):
    """Equal, NaN equal to NaN."""
    return all((x == y) or (isinstance(x, float) and math.isnan(x) and math.isnan(y))
               for x, y in zip(a, b, strict=True))


def by_topic(messages):
    """``{topic: [rest of the tuple]}`` of ``[(topic, ...)]``, in the given order."""
    out = {}
    for topic, *rest in messages:
        out.setdefault(topic, []).append(tuple(rest))
    return out


def scenario_variations(name, count, seed=0):
    """Return a shipped scenario, ``count`` seeded variations of it and their starts and goals."""
    scene = load_scenario(name)
    worlds = world_variations(scene, count, seed)
    start = np.tile(np.asarray(scene.start, float), (count, 1))
    goal = np.tile(np.asarray(scene.goal, float), (count, 1))
    return scene, worlds, start, goal
