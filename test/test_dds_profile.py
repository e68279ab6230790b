"""flexarm's Fast DDS writer profile: when it is applied, what it says, what it saves."""

import os
import re
import sys
import time
import xml.etree.ElementTree as ElementTree

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64

from captured_process import CapturedProcess
from conftest import unique_domain_id
from dds_burst_publisher import event_thread_switches
from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.dds_profile import (
    PROFILE_PATH, PROFILES_VARIABLE, SWITCH_VARIABLE, use_flexarm_profile)

NS = {'dds': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
HERE = os.path.dirname(os.path.abspath(__file__))


# -- when it is applied ------------------------------------------------------------------
def test_an_environment_without_a_profile_gets_flexarms():
    env = {}
    assert use_flexarm_profile(env) == PROFILE_PATH
    assert env == {PROFILES_VARIABLE: PROFILE_PATH}
    env = {'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}
    assert use_flexarm_profile(env) == PROFILE_PATH


def test_a_users_own_profile_file_wins():
    env = {PROFILES_VARIABLE: '/lab/fastdds.xml'}
    assert use_flexarm_profile(env) is None
    assert env == {PROFILES_VARIABLE: '/lab/fastdds.xml'}


@pytest.mark.parametrize('env', [{'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'},
                                 {'RMW_IMPLEMENTATION': 'rmw_zenoh_cpp'},
                                 {SWITCH_VARIABLE: 'off'}, {SWITCH_VARIABLE: ' OFF '}])
def test_another_middleware_or_the_switch_leaves_the_environment_alone(env):
    before = dict(env)
    assert use_flexarm_profile(env) is None
    assert env == before


# -- what it says ------------------------------------------------------------------------
def _seconds(element):
    return int(element.find('dds:sec', NS).text) + int(element.find('dds:nanosec', NS).text) * 1e-9


def test_the_profile_is_the_default_writer_with_the_two_times_and_no_piggyback():
    root = ElementTree.parse(PROFILE_PATH).getroot()
    writers = root.findall('dds:profiles/dds:data_writer', NS)
    assert len(writers) == 1
    assert writers[0].get('is_default_profile') == 'true'
    times = writers[0].find('dds:times', NS)
    names = [child.tag.split('}')[1] for child in times]
    assert names == ['heartbeatPeriod', 'nackSupressionDuration']
    assert _seconds(times.find('dds:heartbeatPeriod', NS)) == pytest.approx(0.1, abs=1e-12)
    assert _seconds(times.find('dds:nackSupressionDuration', NS)) == pytest.approx(
        0.01, abs=1e-12)
    writer_qos = writers[0].find('dds:qos', NS)
    assert [child.tag.split('}')[1] for child in writer_qos] == ['disable_heartbeat_piggyback']
    assert writer_qos.find('dds:disable_heartbeat_piggyback', NS).text.strip() == 'true'
    # Nothing else: reliability, history and durability stay each publisher's ROS QoS.
    assert [child.tag.split('}')[1] for child in writers[0]] == ['qos', 'times']


# -- what it saves -----------------------------------------------------------------------
def _burst_wakeups(domain, switch, profile='lockstep', count=400):
    """
    Run the burst publisher (flexarm's profile on or off) to a subscriber here.

    Return the publisher's event-thread wake-ups during its burst, the samples received,
    and this process's (the reader's) event-thread wake-ups from before the publisher
    started to its end (-1 where no dds.ev thread exists).
    """
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain), SWITCH_VARIABLE: switch}
    env.pop(PROFILES_VARIABLE, None)
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('dds_burst_sink', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    got = []
    node.create_subscription(Float64, '/dds_burst', got.append, qos.fan_in(profile))
    reader_before = event_thread_switches()
    proc = CapturedProcess([sys.executable, os.path.join(HERE, 'dds_burst_publisher.py'),
                            str(count), profile], env)
    try:
        # A bound only a hung process reaches; the count is what is asserted.
        end = time.monotonic() + 60.0
        while proc.proc.poll() is None and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        code = proc.stop(30)
        reader = event_thread_switches() - reader_before if reader_before >= 0 else -1
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    text = ''.join(proc.lines)
    assert code == 0, text
    assert 'XMLPARSER' not in text, text  # Fast DDS's complaint about a profile it refused
    match = re.search(r'event thread wake-ups: (-?\d+)', text)
    assert match, text
    return int(match.group(1)), len(got), reader


def test_the_profile_spares_the_event_thread_a_wakeup_per_sample():
    domain = unique_domain_id()
    without, received, _ = _burst_wakeups(domain, 'off')
    if without < 0:
        pytest.skip('no Fast DDS event thread (dds.ev.*) in the publisher: another '
                    'middleware or Fast DDS version')
    assert received > 0
    with_profile, received, _ = _burst_wakeups(domain, '')
    assert received > 0
    # Without the profile each of the 400 samples wakes the event thread about once (its
    # NACK-suppression timer of 0 s expires between samples 0.5 ms apart); with it, once
    # per 10 ms of the burst and each 0.1 s heartbeat: about 400 * 0.5 / 10 = 20.
    print(f'event thread wake-ups over 400 samples: {without} without the profile, '
          f'{with_profile} with it')
    assert without > 0.5 * 400, without
    assert with_profile < 0.25 * without, (with_profile, without)


def test_the_profile_spares_a_real_time_reader_a_wakeup_per_sample():
    domain = unique_domain_id()
    _, received, without = _burst_wakeups(domain, 'off', 'realtime', 2000)
    if without < 0:
        pytest.skip('no Fast DDS event thread (dds.ev.*) in the reader: another '
                    'middleware or Fast DDS version')
    assert received > 0
    _, received, with_profile = _burst_wakeups(domain, '', 'realtime', 2000)
    assert received > 0
    # A writer keeping one sample puts a heartbeat on each, and each restarts the reader's
    # response timer: measured, 0.3-0.4 wake-ups of the reader's event thread a sample.
    # Without the piggyback the reader hears the 0.1 s heartbeat (20 in the 2 s burst);
    # discovery adds about 60 to both counts.
    print(f'reader event thread wake-ups over 2,000 real-time samples: {without} with '
          f'piggybacked heartbeats, {with_profile} with the profile')
    assert without > 0.15 * 2000, without
    assert with_profile < 0.4 * without, (with_profile, without)
