"""Rewrite a damaged or unclosed bag (e.g. after kill -9) into a valid rosbag2 MCAP file."""

import os
from pathlib import Path
from typing import Optional, Union

from .reader import BagReader, rosbag2_metadata
from .writer import BagWriteError, Rosbag2McapWriter


def recover(path: Union[str, Path], output: Optional[Union[str, Path]] = None) -> dict:
    """
    Copy every readable message of `path` into a properly closed bag.

    :param path: the damaged .mcap file.
    :param output: where to write; None rewrites `path` in place and keeps the damaged original
        as `<path>.damaged`.
    :returns: {path, output, messages, topics: {name: count}, damage: [messages],
        kept_original}.
    """
    source = Path(path)
    target = Path(output) if output is not None else source.with_name(source.name + '.tmp')
    reader = BagReader(source)
    channel_map = {}
    with Rosbag2McapWriter(target, flush_interval=60.0) as writer:
        for msg in reader.messages():
            ch = msg.channel
            out_id = channel_map.get(ch.id)
            if out_id is None:
                definition = ch.definition if ch.schema_encoding == 'ros2msg' else None
                out_id = writer.add_topic(ch.topic, ch.type_name, ch.qos_profiles_yaml,
                                          ch.type_hash or None, definition)
                channel_map[ch.id] = out_id
            writer.write(out_id, msg.data, msg.log_time_ns, msg.publish_time_ns)
        # topics that were declared but have no readable message are kept too
        for ch in reader.channels.values():
            if ch.id not in channel_map:
                definition = ch.definition if ch.schema_encoding == 'ros2msg' else None
                channel_map[ch.id] = writer.add_topic(ch.topic, ch.type_name,
                                                      ch.qos_profiles_yaml,
                                                      ch.type_hash or None, definition)
        old = reader.metadata.get('rosbag2', {})
        custom = {'orthowrist.recovered_from': source.name}
        if old:
            custom['orthowrist.had_rosbag2_metadata'] = 'true'
        # what the recorder received, kept: the recovered bag still says what is missing
        received = ((rosbag2_metadata(reader) or {}).get('custom_data') or {}).get(
            'orthowrist.received')
        if received:
            custom['orthowrist.received'] = received
        writer.close(custom_data=custom)
        counts = writer.counts()
        total = writer.message_count
    kept = None
    if output is None:
        kept = source.with_name(source.name + '.damaged')
        try:
            os.replace(source, kept)
            os.replace(target, source)
        except OSError as exc:
            raise BagWriteError(exc.errno, f'cannot put the recovered bag in place of {source}: '
                                f'{exc.strerror}', str(source)) from None
        target = source
    return {
        'path': str(source), 'output': str(target), 'messages': total, 'topics': counts,
        'damage': [str(d) for d in reader.damage], 'kept_original': str(kept) if kept else None,
    }
