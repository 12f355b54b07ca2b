"""
Several robots in one process: N simulated robots and/or N planners in ``robot0..robotN-1``.

``python -m ripf_nav.tools.multi_robot sims --count 10 --spacing 10``
``python -m ripf_nav.tools.multi_robot planners --count 10 [--set NAME=VALUE ...]``
``python -m ripf_nav.tools.multi_robot both --count 3 [--ros-args -p use_sim_time:=false]``

Each robot is an unchanged :class:`~ripf_nav.ros.sim_node.SimRobotNode` and/or
:class:`~ripf_nav.ros.planner_node.PlannerNode` in namespace ``<prefix><i>`` (so its topics are
``/robot3/pose``, ``/robot3/cmd_vel``, ...); robot ``i``'s sim has ``offset`` =
``(spacing * i, 0)``, which shifts the scenario's start and obstacles, and its planner takes
the shifted obstacles from ``/robot<i>/obstacles``.  Each sim's LiDAR sees the other robots
(``peers``).  All nodes share one rclpy context and one
``SingleThreadedExecutor``; they run on wall time (one ``/clock`` cannot serve several sims, so
``publish_clock`` is refused with more than one sim).

``--set NAME=VALUE`` (YAML value, repeatable) sets a parameter on every node that declares it
(e.g. ``mocap_rate=50`` on the sims, ``k_att=2`` on the planners, ``frame_id`` on both); a name
no node declares is an error.  Arguments after ``--ros-args`` go to rclpy for every node.
SIGINT and SIGTERM stop the spin loop; every planner then publishes its last zero command
while the context is alive (all planners first, then one shared wait for the
acknowledgements, see :func:`last_words`), and the process exits 0.  Bad input exits 2 with
a one-line reason.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from typing import Any, Dict, List, Optional, Sequence

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from ripf_nav.core.params import PlannerParams
from ripf_nav.io.config import parse_set_options
from ripf_nav.ros import sim_node
from ripf_nav.ros.planner_node import PlannerNode
from ripf_nav.ros.runner import run_nodes
from ripf_nav.ros.sim_node import SimRobotNode

KINDS = ('sims', 'planners', 'both')
#: Parameter defaults by node kind, to give ``--set`` values the declared type (50 -> 50.0).
SIM_DEFAULTS = {name: default for name, default, _ in sim_node.PARAMETERS}
PLANNER_DEFAULTS = {f.name: f.default for f in dataclasses.fields(PlannerParams)}
COMMON_DEFAULTS = {'use_sim_time': False}
ACK_TIMEOUT = 1.0   #: [s] for all planners' last words together


def namespaces(count: int, prefix: str = 'robot', first: int = 0) -> List[str]:
    """``['robot0', 'robot1', ...]``: the namespace of each robot."""
    return [f'{prefix}{first + i}' for i in range(count)]


def typed_value(value: Any, default: Any) -> Any:
    """
    Return ``value`` with the type of ``default``.

    Ints become floats for float parameters and tuples or lists become lists (of floats where
    the default's elements are floats).
    """
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, (list, tuple)) and isinstance(value, (list, tuple)):
        floats = any(isinstance(v, float) for v in default)
        return [float(v) if floats and isinstance(v, int) and not isinstance(v, bool) else v
                for v in value]
    return value


def overrides_for(values: Dict[str, Any], defaults: Dict[str, Any]) -> List[Parameter]:
    """Return the ``--set`` values a node with these parameter ``defaults`` declares, typed."""
    known = dict(COMMON_DEFAULTS, **defaults)
    return [Parameter(name, value=typed_value(value, known[name]))
            for name, value in values.items() if name in known]


def check_names(values: Dict[str, Any], kind: str) -> None:
    """Raise ValueError for a ``--set`` name no node of ``kind`` declares."""
    known = set(COMMON_DEFAULTS)
    if kind in ('sims', 'both'):
        known |= set(SIM_DEFAULTS)
    if kind in ('planners', 'both'):
        known |= set(PLANNER_DEFAULTS)
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f'--set {unknown[0]}: no {kind} node declares this parameter')


def make_nodes(kind: str, count: int, spacing: float = 10.0, prefix: str = 'robot',
               first: int = 0, values: Optional[Dict[str, Any]] = None,
               context=None) -> List[Node]:
    """
    Create the nodes: for each robot its sim and planner.

    The sim for kind ``sims``/``both``, the planner for ``planners``/``both``.

    Parameters
    ----------
    kind : str
        ``sims``, ``planners`` or ``both``.
    count : int
        Number of robots, >= 1.
    spacing : float
        Robot ``i``'s sim ``offset`` is ``[spacing * (first + i), 0]`` [m] unless ``values``
        sets ``offset``.
    prefix, first : str, int
        Namespaces ``prefix + str(first + i)``.
    values : dict, optional
        ``--set`` values; each node takes those it declares.
    context : rclpy.Context, optional
        Forwarded to every node.

    Returns
    -------
    list of rclpy.node.Node
        Sims first, then planners.

    Raises
    ------
    ValueError
        A node refused its parameters (the nodes made so far are destroyed).

    """
    values = dict(values or {})
    if kind not in KINDS:
        raise ValueError(f'kind {kind!r}: must be one of {", ".join(KINDS)}')
    if count < 1:
        raise ValueError(f'--count {count}: must be >= 1')
    check_names(values, kind)
    if kind in ('sims', 'both') and count > 1 and values.get('publish_clock'):
        raise ValueError('publish_clock: several sims cannot share one /clock; run on wall time')
    extra = {} if context is None else {'context': context}
    nodes: List[Node] = []
    try:
        if kind in ('sims', 'both'):
            for index, namespace in enumerate(namespaces(count, prefix, first)):
                sim_values = dict({'offset': [spacing * (first + index), 0.0]}, **values)
                nodes.append(SimRobotNode(
                    namespace=namespace,
                    parameter_overrides=overrides_for(sim_values, SIM_DEFAULTS), **extra))
        sims = [node for node in nodes if isinstance(node, SimRobotNode)]
        for sim in sims:     # each robot's LiDAR sees the others
            sim.peers = [other for other in sims if other is not sim]
        if kind in ('planners', 'both'):
            for namespace in namespaces(count, prefix, first):
                nodes.append(PlannerNode(
                    namespace=namespace,
                    parameter_overrides=overrides_for(values, PLANNER_DEFAULTS), **extra))
    except BaseException:
        for node in nodes:
            node.destroy_node()
        raise
    return nodes


def last_words(nodes: Sequence[Node], ack_timeout: float = ACK_TIMEOUT) -> None:
    """
    Publish every planner's last words (final diagnostics, then a zero command).

    All acknowledged within one shared ``ack_timeout`` [s].

    The messages and their order are :meth:`PlannerNode.on_shutdown`'s; only the waits for
    the subscribers' acknowledgements overlap.  Called one planner after the other,
    ``on_shutdown`` waits up to 0.5 s per publisher, and rclpy holds the GIL while it waits,
    so ten planners took about ten seconds to stop.  Other nodes with an ``on_shutdown``
    have it called as it is.
    """
    planners = [node for node in nodes if isinstance(node, PlannerNode)]
    for node in nodes:
        if not isinstance(node, PlannerNode) and hasattr(node, 'on_shutdown'):
            node.on_shutdown()
    for node in planners:
        node.publish_diagnostics(shutting_down=True)
        node.publish_command(node.session.shutdown(), node.now())
    deadline = time.monotonic() + ack_timeout
    for node in planners:
        for publisher in (node.diag_pub, node.cmd_pub):
            remaining = max(deadline - time.monotonic(), 0.0)
            publisher.wait_for_all_acked(timeout=Duration(seconds=remaining))


def build_parser() -> argparse.ArgumentParser:
    """Build the argparse front-end (arguments after ``--ros-args`` are not parsed here)."""
    parser = argparse.ArgumentParser(
        prog='python -m ripf_nav.tools.multi_robot', description=__doc__.strip().splitlines()[0])
    parser.add_argument('kind', choices=KINDS, help='what to host for each robot')
    parser.add_argument('--count', type=int, default=10, help='number of robots (default 10)')
    parser.add_argument('--spacing', type=float, default=10.0,
                        help='robot i is shifted by (spacing * i, 0) [m] (default 10)')
    parser.add_argument('--prefix', default='robot', help='namespace prefix (default robot)')
    parser.add_argument('--first', type=int, default=0, help='index of the first robot')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='parameter for every node that declares it (YAML value); '
                        'repeatable')
    return parser


def split_ros_args(argv: Sequence[str]):
    """``(ours, ros)``: the arguments before ``--ros-args`` and ``--ros-args ...`` itself."""
    argv = list(argv)
    if '--ros-args' in argv:
        index = argv.index('--ros-args')
        return argv[:index], argv[index:]
    return argv, []


def main(argv: Optional[List[str]] = None) -> int:
    """Run until SIGINT/SIGTERM; 0 after a signal, 2 on bad input."""
    argv = sys.argv[1:] if argv is None else list(argv)
    ours, ros_args = split_ros_args(argv)
    parser = build_parser()
    args = parser.parse_args(ours)       # exits 2 with argparse's message
    logger = rclpy.logging.get_logger('ripf_multi_robot')
    try:
        values = parse_set_options(args.set)
    except ValueError as error:
        logger.error(f'refusing to start: {error}')
        return 2

    def factory() -> List[Node]:
        nodes = make_nodes(args.kind, args.count, args.spacing, args.prefix, args.first, values)
        logger.info(f'hosting {args.kind} for {args.count} robots: '
                    f'{", ".join(namespaces(args.count, args.prefix, args.first))}')
        return nodes

    return run_nodes(factory, [sys.argv[0], *ros_args], last_words=last_words)


if __name__ == '__main__':
    raise SystemExit(main())
