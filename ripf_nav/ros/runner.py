"""
Run a node with our own SIGINT/SIGTERM handling, so its last messages still go out.

rclpy's default handler shuts the context down before a ``finally`` block runs, which would
drop the planner's final zero command.  Here a signal only records that a stop was asked for;
the spin loop then calls the node's ``on_shutdown()`` while the context is alive, destroys the
nodes, shuts the context down and exits 0.

Signals are handled the same way during the whole teardown, not only while spinning:
``timeout -s INT ros2 launch ...`` and a terminal's Ctrl-C under launch deliver SIGINT twice
(the process group's, then the one launch forwards), CI sends SIGINT then SIGTERM, and any
of these may arrive while ``destroy_node`` runs.  The handler is idempotent: a second or third
signal is recorded and changes nothing.  Once the nodes are gone, a process's ``main`` leaves
SIGINT and SIGTERM ignored (the process is exiting; SIGKILL still ends it), because Python
restores the default handlers late in interpreter finalization and a signal there would kill
the process with ``-SIGINT`` after a clean stop.  In-process callers pass
``restore_signals=True`` to get their previous handlers back instead.
"""

from __future__ import annotations

import signal
from typing import Callable, List, Optional, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

#: Spin granularity: how quickly a signal is noticed [s].
SPIN_PERIOD = 0.05
#: The signals that stop a node.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _last_words(nodes: Sequence[Node]) -> None:
    for node in nodes:
        shutdown = getattr(node, 'on_shutdown', None)
        if shutdown is not None:
            shutdown()


def _destroy(nodes: Sequence[Node], executor: Optional[SingleThreadedExecutor]) -> bool:
    """
    Shut the executor down and destroy every node, even if one of them fails.

    Returns
    -------
    bool
        True when every step succeeded.

    """
    logger = rclpy.logging.get_logger('ripf_nav')
    steps = ([executor.shutdown] if executor is not None else []) + [
        node.destroy_node for node in nodes]
    ok = True
    for step in steps:
        try:
            step()
        except Exception as error:   # noqa: BLE001 -- report it and go on destroying the rest
            logger.error(f'shutdown: {step.__qualname__} failed: {error}')
            ok = False
    return ok


def run_nodes(factory: Callable[[], Sequence[Node]], args: Optional[List[str]] = None,
              last_words: Callable[[Sequence[Node]], None] = _last_words,
              restore_signals: bool = False) -> int:
    """
    Spin the nodes ``factory()`` makes until SIGINT/SIGTERM, then let them say last words.

    ``last_words(nodes)`` runs while the context is alive (default: each ``on_shutdown()``);
    then the nodes are destroyed and the context shut down, all under our signal handler.

    Parameters
    ----------
    factory : callable
        Returns the nodes to spin; ``ValueError``/``ParameterException`` means bad input.
    args : list of str, optional
        Command line for ``rclpy.init`` (``sys.argv`` when None).
    last_words : callable
        Called with the nodes after the stop, before they are destroyed.
    restore_signals : bool
        Restore the previous SIGINT/SIGTERM handlers at the end (for in-process callers);
        by default they are left ignored, as suits a process that is about to exit.

    Returns
    -------
    int
        The process exit code: 0 after a signal, 1 when the teardown failed, 2 when a node
        refused its parameters.

    """
    stop: List[int] = []

    def request_stop(signum, _frame):
        stop.append(signum)     # idempotent: only the first one matters, none raises

    previous = {sig: signal.signal(sig, request_stop) for sig in STOP_SIGNALS}
    logger = rclpy.logging.get_logger('ripf_nav')
    code = 0
    nodes: Sequence[Node] = ()
    executor = None
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        try:
            nodes = list(factory())
        except (ValueError, ParameterException) as error:
            logger.error(f'refusing to start: {error}')
            code = 2
            return code
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        while rclpy.ok() and not stop:
            executor.spin_once(timeout_sec=SPIN_PERIOD)
        if stop:
            logger.info(f'{signal.Signals(stop[0]).name}: stopping')
        if rclpy.ok():
            last_words(nodes)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # Still under request_stop: a signal arriving now is recorded, never raised.
        if not _destroy(nodes, executor) and code == 0:
            code = 1
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler if restore_signals else signal.SIG_IGN)
    return code


def run_node(factory: Callable[[], Node], args: Optional[List[str]] = None) -> int:
    """:func:`run_nodes` for one node."""
    return run_nodes(lambda: [factory()], args)
