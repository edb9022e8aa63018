"""The diagnostics' CDR bytes against rclpy's serialization of the same DiagnosticArray."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue as RosKeyValue
from hypothesis import given, settings, strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from orthowrist_ros.interface import ERROR, OK, STALE, WARN
from orthowrist_ros.runtime.diagnostics import (
    _diagnostic_array_writer, diagnostic_array_bytes, level_of, status)

_text = st.text(st.characters(blacklist_categories=('Cs',), blacklist_characters='\x00'),
                max_size=12)
_status = st.builds(
    lambda name, level, message, hw, values: status(name, level, message, values, hw),
    _text, st.sampled_from((OK, WARN, ERROR, STALE)), _text, _text,
    st.dictionaries(_text, st.one_of(st.floats(allow_nan=True), st.integers(), _text,
                                     st.booleans()), max_size=5))


def _typed(stamp_ns, statuses):
    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.status = [DiagnosticStatus(level=s.level, name=s.name, message=s.message,
                                   hardware_id=s.hardware_id,
                                   values=[RosKeyValue(key=k, value=v) for k, v in s.values])
                  for s in statuses]
    return msg


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2 ** 31 * 10 ** 9 - 1), st.lists(_status, max_size=6))
def test_bytes_equal_rclpy_serialization(stamp_ns, statuses):
    # The same length and fields as rclpy writes (its padding bytes are uninitialised, so
    # the bytes themselves are not compared), and ours read back by rclpy.
    data = diagnostic_array_bytes(stamp_ns, statuses)
    assert len(data) == len(serialize_message(_typed(stamp_ns, statuses)))
    back = deserialize_message(data, DiagnosticArray)
    assert back.header.stamp.sec * 10 ** 9 + back.header.stamp.nanosec == stamp_ns
    assert [(level_of(s), s.name, s.message, s.hardware_id,
             [(kv.key, kv.value) for kv in s.values]) for s in back.status] == \
        [(level_of(s), s.name, s.message, s.hardware_id, list(s.values)) for s in statuses]


def test_status_formats_values_as_the_message_did():
    s = status('n: x', WARN, 'text', {'a': 0.1234567891, 'b': 3, 'c': 'u'})
    assert s.level == b'\x01' and level_of(s) == WARN
    assert [(kv.key, kv.value) for kv in s.values] == [('a', '0.123457'), ('b', '3'),
                                                       ('c', 'u')]


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2 ** 31 * 10 ** 9 - 1), st.lists(_status, max_size=6), _text)
def test_bytes_equal_the_field_by_field_writer(stamp_ns, statuses, hardware_id):
    # The one-pass packing against CdrWriter field by field: the same bytes, padding too.
    assert diagnostic_array_bytes(stamp_ns, statuses, hardware_id) == \
        _diagnostic_array_writer(stamp_ns, statuses, hardware_id)
