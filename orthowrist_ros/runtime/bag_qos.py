"""rclpy QoS profiles of the rosbag2 `offered_qos_profiles` a bag holds (bag/qos.py).

The bag layer reads and writes the profiles as plain dicts without ROS; the nodes that
record and play (recorder_node, player_node) turn them into rclpy profiles here.
"""

from typing import Any, Dict

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from ..bag.qos import INFINITE_NS, normalised


def profile_to_rclpy(profile: Dict[str, Any]) -> Any:
    """Convert a profile dict to an rclpy.qos.QoSProfile (durations saturate at infinite)."""
    p = normalised(profile)

    def duration(key: str) -> Duration:
        ns = p[key]['sec'] * 1_000_000_000 + p[key]['nsec']
        return Duration(nanoseconds=min(ns, INFINITE_NS))

    def enum(cls: Any, key: str) -> Any:
        return cls[p[key].upper()]

    return QoSProfile(
        history=enum(HistoryPolicy, 'history'), depth=max(p['depth'], 1),
        reliability=enum(ReliabilityPolicy, 'reliability'),
        durability=enum(DurabilityPolicy, 'durability'),
        deadline=duration('deadline'), lifespan=duration('lifespan'),
        liveliness=enum(LivelinessPolicy, 'liveliness'),
        liveliness_lease_duration=duration('liveliness_lease_duration'),
        avoid_ros_namespace_conventions=p['avoid_ros_namespace_conventions'])
