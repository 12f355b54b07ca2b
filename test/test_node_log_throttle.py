"""
The planner node's log of rejected inputs and track events: throttled per kind, bounded.

A real node in its own context; what it logged is read from its throttle memory (the kinds and
when each was last logged), and the text lines from a logger wrapper.
"""

import rclpy
from ripf_nav.ros.planner_node import (PlannerNode, REJECTION_KINDS_KEPT,
                                       TRACK_EVENTS_LOGGED)


class _Lines:
    """The node's logger, keeping each warning's text."""

    def __init__(self, logger):
        self.logger, self.lines = logger, []

    def warning(self, text):
        self.lines.append(text)
        self.logger.warning(text)

    def __getattr__(self, name):
        return getattr(self.logger, name)


def _node():
    context = rclpy.Context()
    rclpy.init(context=context)
    node = PlannerNode(context=context)
    lines = _Lines(node.get_logger())
    node.get_logger = lambda: lines
    return context, node, lines


def test_a_list_of_many_track_events_logs_a_few_and_counts_the_rest():
    context, node, lines = _node()
    try:
        node.session.track_events = tuple(
            f'track people/{i} not tracked: the key appears 2 times in one list'
            for i in range(100))
        for _ in range(3):                  # three lists within the throttle period
            node.log_track_events('obstacles')
        assert len(lines.lines) == TRACK_EVENTS_LOGGED + 1, lines.lines
        assert lines.lines[-1] == f'obstacles: {100 - TRACK_EVENTS_LOGGED} more track events'
        assert lines.lines[0].startswith('obstacles: track people/0 not tracked')
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_the_throttle_memory_forgets_its_oldest_kind_not_every_kind():
    context, node, lines = _node()
    try:
        node.reject('pose rejected: frame', kind='pose frame')
        for i in range(REJECTION_KINDS_KEPT + 5):
            node.reject(f'kind {i}', kind=f'kind {i}')
        kinds = list(node.rejections_logged)
        assert len(kinds) == REJECTION_KINDS_KEPT
        assert kinds[-1] == f'kind {REJECTION_KINDS_KEPT + 4}'
        assert 'pose frame' not in kinds and 'kind 0' not in kinds and 'kind 6' in kinds
        node.reject('kind 6 again', kind='kind 6')        # still within its period: not logged
        assert lines.lines[-1] == f'kind {REJECTION_KINDS_KEPT + 4}'
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
