"""QoS profiles <-> rosbag2 Jazzy `offered_qos_profiles` YAML (metadata version 9).

A profile is handled as a plain dict with the keys rosbag2 writes: history, depth, reliability,
durability, deadline, lifespan, liveliness_lease_duration ({sec, nsec}), liveliness and
avoid_ros_namespace_conventions. Enum values are the lower-case names rosbag2 Jazzy writes
(`keep_last`, `reliable`, `transient_local`, ...). rclpy is only imported by the functions
converting from/to rclpy.qos.QoSProfile.
"""

from typing import Any, Dict, List

import yaml

from ..errors import OrthowristError

INFINITE_NS = 2 ** 63 - 1
_FIELDS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
           'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
_ENUMS = {
    'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'unknown', 'best_available'),
    'liveliness': ('system_default', 'automatic', 'deprecated', 'manual_by_topic', 'unknown',
                   'best_available'),
}


class QosFormatError(OrthowristError, ValueError):
    """An offered_qos_profiles text is not a list of rosbag2 QoS profiles."""


def duration_dict(nanoseconds: int) -> Dict[str, int]:
    """Split a duration in ns into rosbag2's {sec, nsec}."""
    sec, nsec = divmod(int(nanoseconds), 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}


def default_profile(reliability: str = 'reliable', durability: str = 'volatile',
                    depth: int = 10) -> Dict[str, Any]:
    """Return a complete profile dict (keep_last, infinite durations, automatic liveliness)."""
    return {
        'history': 'keep_last', 'depth': depth, 'reliability': reliability,
        'durability': durability, 'deadline': duration_dict(INFINITE_NS),
        'lifespan': duration_dict(INFINITE_NS), 'liveliness': 'automatic',
        'liveliness_lease_duration': duration_dict(INFINITE_NS),
        'avoid_ros_namespace_conventions': False,
    }


def normalised(item: Any) -> Dict[str, Any]:
    """Return a profile dict with every field, enums as lower-case names; refuse a bad one."""
    if not isinstance(item, dict):
        raise QosFormatError(f'QoS profile is not a mapping: {item!r}')
    missing = [key for key in _FIELDS if key not in item]
    if missing:
        raise QosFormatError(f'QoS profile lacks {", ".join(missing)}')
    out: Dict[str, Any] = {}
    for key in _FIELDS:
        value = item[key]
        if key in _ENUMS:
            names = _ENUMS[key]
            if isinstance(value, int) and not isinstance(value, bool):
                if not 0 <= value < len(names):
                    raise QosFormatError(f'{key} = {value} is out of range')
                value = names[value]
            value = str(value).lower()
            if value not in names:
                raise QosFormatError(f'{key} = {value!r} is not one of {", ".join(names)}')
        elif key in _DURATIONS:
            if not isinstance(value, dict) or {'sec', 'nsec'} - set(value):
                raise QosFormatError(f'{key} is not a {{sec, nsec}} mapping: {value!r}')
            value = {'sec': int(value['sec']), 'nsec': int(value['nsec'])}
        elif key == 'depth':
            value = int(value)
        else:
            value = bool(value)
        out[key] = value
    return out


def dump_profiles(profiles: List[Dict[str, Any]]) -> str:
    """Serialise profile dicts to the offered_qos_profiles YAML text (a block sequence)."""
    if not profiles:
        return ''
    return yaml.safe_dump([normalised(p) for p in profiles], default_flow_style=False,
                          sort_keys=False).rstrip('\n')


def parse_profiles(text: str) -> List[Dict[str, Any]]:
    """Parse offered_qos_profiles YAML (string or integer enums) into normalised dicts."""
    if not text or not text.strip():
        return []
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise QosFormatError(f'offered_qos_profiles is not YAML: {exc}') from None
    if not isinstance(data, list):
        raise QosFormatError('offered_qos_profiles is not a YAML sequence')
    return [normalised(item) for item in data]


def profile_from_rclpy(qos: Any) -> Dict[str, Any]:
    """Convert an rclpy.qos.QoSProfile (e.g. from get_publishers_info_by_topic) to a dict."""
    def enum_name(value: Any) -> str:
        return value.name.lower()

    return normalised({
        'history': enum_name(qos.history), 'depth': qos.depth,
        'reliability': enum_name(qos.reliability), 'durability': enum_name(qos.durability),
        'deadline': duration_dict(qos.deadline.nanoseconds),
        'lifespan': duration_dict(qos.lifespan.nanoseconds),
        'liveliness': enum_name(qos.liveliness),
        'liveliness_lease_duration': duration_dict(qos.liveliness_lease_duration.nanoseconds),
        'avoid_ros_namespace_conventions': qos.avoid_ros_namespace_conventions,
    })
