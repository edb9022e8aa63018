"""recorder_node: a wanted topic it cannot record makes its bag status WARN, never OK."""

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter

from orthowrist_ros.nodes.recorder_node import RecorderNode

pytestmark = pytest.mark.ros


def test_an_unrecordable_topic_is_not_reported_ok(ros_context, tmp_path):
    recorder = RecorderNode(context=ros_context, parameter_overrides=[
        Parameter('output_dir', value=str(tmp_path)), Parameter('output', value='r.mcap'),
        Parameter('topics', value=['/nothing_here'])])
    try:
        assert recorder.bag_status().level == DiagnosticStatus.OK
        # What discover() keeps for a type whose definition is not installed.
        recorder.unrecordable['/custom'] = 'my_msgs/msg/Thing: no definition'
        status = recorder.bag_status()
        assert status.level == DiagnosticStatus.WARN
        assert '/custom' in status.message and 'not recorded' in status.message
        assert {kv.key: kv.value for kv in status.values}['unrecordable'] == '1'
    finally:
        recorder.close()
        recorder.destroy_node()
