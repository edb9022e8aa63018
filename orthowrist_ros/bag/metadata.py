"""The rosbag2 metadata of a bag (metadata.yaml, and the MCAP `rosbag2` record): Jazzy, v9."""

from typing import Dict, Iterable, Optional

from . import qos as qos_yaml

METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'


def bagfile_information(file_name: str, start_ns: int, duration_ns: int, count: int,
                        topics: Iterable, custom_data: Optional[Dict[str, str]] = None) -> dict:
    """Return the bagfile information of one MCAP file as rosbag2 writes it.

    start_ns [ns since the epoch], duration_ns [ns]: of the messages written, `count` of
    them; topics: writer.TopicRecord of each (name, type_name, qos_profiles_yaml, type_hash,
    written).
    """
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration_ns},
        'starting_time': {'nanoseconds_since_epoch': start_ns},
        'message_count': count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.name,
                    'type': t.type_name,
                    'serialization_format': 'cdr',
                    'offered_qos_profiles': qos_yaml.parse_profiles(t.qos_profiles_yaml),
                    'type_description_hash': t.type_hash,
                },
                'message_count': t.written,
            }
            for t in topics
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{
            'path': file_name,
            'starting_time': {'nanoseconds_since_epoch': start_ns},
            'duration': {'nanoseconds': duration_ns},
            'message_count': count,
        }],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ROS_DISTRO,
    }
