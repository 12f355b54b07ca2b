"""Bag I/O: rosbag2 directories (metadata.yaml version 9, MCAP storage), no rclpy here."""

from ripf_nav.io.bag.writer import (BagExistsError, BagWriter, MessageDefinitions, qos_to_dict,
                                    TopicDefinition)

__all__ = [
    'BagExistsError',
    'BagWriter',
    'MessageDefinitions',
    'TopicDefinition',
    'qos_to_dict',
]
