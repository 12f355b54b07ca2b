"""Shared test helpers: run the installed console script the way a user would."""

import os
from pathlib import Path
import subprocess
import sys

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader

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
            except (McapError, EOFError, ValueError):   # the end of what is written so far
                pass
    except FileNotFoundError:
        pass
    return out


def count_on_disk(mcap_path, topic):
    """How many messages of ``topic`` :func:`messages_on_disk` finds."""
    return sum(1 for name, *_ in messages_on_disk(mcap_path) if name == topic)
