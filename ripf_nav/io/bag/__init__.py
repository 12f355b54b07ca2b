"""Bag I/O: rosbag2 directories (metadata.yaml version 9, MCAP storage), no rclpy here."""

from ripf_nav.io.bag.writer import BagExistsError, BagWriter, MessageDefinitions, TopicDefinition

__all__ = ['BagExistsError', 'BagWriter', 'MessageDefinitions', 'TopicDefinition']
