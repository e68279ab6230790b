"""
The message kinds real robots' bags bring, from independently written bags.

Humble-era controller states without definitions (each published control_msgs layout),
scalar std_msgs topics, numeric arrays named by ``--joints``, a custom type given with
``--msg-path``, and the smaller cases of issue 13 (velocity fields, NaN values and
efforts, ``--topic`` on a JointState, ``--list-topics`` when piped, an mcap with only its
magic bytes, an output file in a missing folder).
"""

import bag_fixtures as bf
import numpy as np
from numpy.testing import assert_allclose
import pytest

from flexarm_control.cli import main
from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.options import UsageError
from flexarm_control.evaluation.pipeline import evaluate_bag
from flexarm_control.evaluation.report import format_report

JTC = bf.JTC_STATE
POINT_FIELDS = {
    # The field lists control_msgs published (JointTrajectoryPoint fields, multi-DOF ones).
    'humble-4.0': (['desired', 'actual', 'error'], ['desired', 'actual', 'error'], False),
    'humble-4.4': (['reference', 'feedback', 'error', 'output', 'desired', 'actual'],
                   ['reference', 'feedback', 'error', 'output', 'desired', 'actual'], False),
    'iron-5.0': (['reference', 'feedback', 'error', 'output'],
                 ['reference', 'feedback', 'error', 'output'], False),
    'jazzy-5.3': (['reference', 'feedback', 'error', 'output'],
                  ['reference', 'feedback', 'error', 'output'], True),
}


def jtc_definition(layout):
    points, multi, scaling = POINT_FIELDS[layout]
    lines = ['std_msgs/Header header', 'string[] joint_names']
    lines += [f'trajectory_msgs/JointTrajectoryPoint {p}' for p in points]
    lines += ['string[] multi_dof_joint_names']
    lines += [f'trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_{p}' for p in multi]
    if scaling:
        lines.append('float64 speed_scaling_factor')
    return '\n'.join(lines) + '\n'


def jtc_messages(layout, fill, samples=400):
    """Build controller states with ``fill`` = (reference field, measured field) filled."""
    points, multi, scaling = POINT_FIELDS[layout]
    stamps = bf.T0_NS + bf.MEASURED_PERIOD_NS * np.arange(samples, dtype=np.int64)
    seconds = (stamps - bf.T0_NS) * 1e-9
    reference, error = bf.reference_position(seconds), bf.tracking_error(seconds)
    messages = []
    for k, ns in enumerate(stamps):
        message = {'header': bf.header(ns), 'joint_names': list(bf.JOINTS),
                   'multi_dof_joint_names': []}
        for name in points:
            message[name] = bf.point(())
        message[fill[0]] = bf.point(reference[k])
        message[fill[1]] = bf.point(reference[k] - error[k])
        message['error'] = bf.point(error[k])
        for name in multi:
            message[f'multi_dof_{name}'] = bf.empty_multi_dof_point()
        if scaling:
            message['speed_scaling_factor'] = 1.0
        messages.append((int(ns) + bf.LATENCY_NS, message))
    return bf.Topic('/arm_controller/controller_state', JTC, messages), error


def encoded(topic, definition_text):
    """Return the topic with every message CDR-encoded by mcap-ros2-support (bytes payloads)."""
    from mcap_ros2._dynamic import serialize_dynamic
    text = bf.definition(bf.jazzy_store(definition_text), JTC)
    encode = serialize_dynamic(JTC, text)[JTC]
    return bf.Topic(topic.name, topic.msgtype, [(ns, bytes(encode(m))) for ns, m in
                                                topic.messages]), text


@pytest.mark.parametrize('layout, fill', [
    ('humble-4.0', ('desired', 'actual')),
    ('humble-4.4', ('reference', 'feedback')),
    ('humble-4.4', ('desired', 'actual')),
    ('iron-5.0', ('reference', 'feedback')),
    ('jazzy-5.3', ('reference', 'feedback')),
])
@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_controller_state_without_definitions(tmp_path, layout, fill, storage):
    topic, error = jtc_messages(layout, fill)
    if storage == 'sqlite3':
        raw, _ = encoded(topic, jtc_definition(layout))
        bag = bf.write_humble_sqlite(tmp_path / 'humble', [raw])
    else:
        text = bf.definition(bf.jazzy_store(jtc_definition(layout)), JTC)
        bag = bf.write_mcap_file(tmp_path / 'humble' / 'humble_0.mcap', [topic],
                                 definitions={JTC: text}, with_definitions=False,
                                 metadata_version=5).parent
    evaluation = evaluate_bag(bag, topic=topic.name)
    assert evaluation.settings['reference'] == f'{topic.name}:{fill[0]}'
    assert evaluation.settings['measured'] == f'{topic.name}:{fill[1]}'
    assert_allclose(evaluation.aligned.error, error, rtol=0, atol=1e-15)
    assert {e['decoder'] for e in evaluation.topics.values()} == {'numpy'}
    release = {'humble-4.0': 'control_msgs 4.0-4.3', 'humble-4.4': 'control_msgs 4.4-4.8',
               'iron-5.0': 'control_msgs 5.0-5.2', 'jazzy-5.3': 'speed_scaling_factor'}[layout]
    assert any('bundled' in n and release in n for n in evaluation.notices), evaluation.notices


def test_bytes_that_fit_no_layout_ask_for_the_definition(tmp_path):
    topic = bf.Topic('/arm_controller/controller_state', JTC,
                     [(ns, b'\x00\x01\x00\x00' + bytes(13)) for ns in range(3)])
    bag = bf.write_humble_sqlite(tmp_path / 'odd', [topic])
    with pytest.raises(BagError, match='fit none of the bundled layouts.*--msg-path'):
        evaluate_bag(bag, topic=topic.name)


def scalar_topic(name, msgtype, times_ns, values, integer=False):
    cast = int if integer else float
    return bf.Topic(name, msgtype, [(int(t), {'data': cast(v)}) for t, v in
                                    zip(times_ns, values)])


@pytest.mark.parametrize('msgtype', ['std_msgs/msg/Int32', 'std_msgs/msg/Float64'])
def test_scalar_set_point_and_measurement(tmp_path, msgtype):
    """A 1-DOF robot logging a set-point and a measurement as plain numbers."""
    integer = msgtype.endswith('Int32')
    measured_ns = bf.T0_NS + bf.MEASURED_PERIOD_NS * np.arange(500, dtype=np.int64)
    set_ns = bf.T0_NS + 2_500_000 + 20_000_000 * np.arange(25, dtype=np.int64)
    set_values = np.round(1000 * np.sin(np.arange(25) * 0.3))
    measured_values = np.round(900 * np.sin(np.arange(500) * 0.015))
    topics = [scalar_topic('/servo/setpoint', msgtype, set_ns, set_values, integer),
              scalar_topic('/servo/position', msgtype, measured_ns, measured_values, integer)]
    bag = bf.write_rosbags_bag(tmp_path / 'servo', topics)
    evaluation = evaluate_bag(bag, reference='/servo/setpoint', measured='/servo/position',
                              joints=['axis'], unit='counts')
    held = np.searchsorted(set_ns, measured_ns, side='right') - 1
    evaluated = held >= 0
    expected = set_values[held[evaluated]] - measured_values[evaluated]
    assert list(evaluation.result.signals) == ['axis']
    stats = evaluation.result.signals['axis']
    assert stats.unit == 'counts' and stats.samples == expected.size
    assert_allclose(evaluation.aligned.error[:, 0], expected, rtol=0, atol=0)
    assert_allclose([stats.max, stats.rms],
                    [np.abs(expected).max(), np.sqrt(np.mean(expected ** 2))], rtol=1e-12)
    assert evaluation.settings['time_source'] == 'receive'  # numbers carry no header
    assert evaluation.topics['measured']['kind'] == 'scalar'
    unnamed = evaluate_bag(bag, reference='/servo/setpoint', measured='/servo/position')
    assert list(unnamed.result.signals) == ['joint_0']


def test_float64_multi_arrays_named_by_joints(tmp_path, scenario_setpoints):
    scenario = scenario_setpoints
    commands = bf.Topic('/forward_position_controller/commands', bf.FLOAT_ARRAY,
                        [(ns, bf.float_array(m['position'])) for ns, m in
                         scenario.reference.messages])
    feedback = bf.Topic('/feedback', bf.FLOAT_ARRAY, [
        (ns, bf.float_array(m['position'])) for ns, m in scenario.measured.messages])
    bag = bf.write_rosbags_bag(tmp_path / 'arrays', [commands, feedback])
    evaluation = evaluate_bag(bag, reference=commands.name, measured='/feedback',
                              joints=['a', 'b', 'c'])
    assert list(evaluation.result.signals) == ['a', 'b', 'c']
    assert evaluation.settings['matching'] == 'index'
    assert any('names from --joints' in n for n in evaluation.notices)
    # On the receive clock both arrive with the same latency: the same held set-points.
    assert_allclose(evaluation.aligned.error, scenario.expected_error, rtol=0, atol=1e-15)
    with pytest.raises(BagError, match='--joints gives 2 names for the 3 unnamed columns'):
        evaluate_bag(bag, reference=commands.name, measured='/feedback', joints=['a', 'b'])


@pytest.fixture
def scenario_setpoints():
    return bf.setpoint_scenario(samples=300)


SERVO_DEFINITION = """std_msgs/Header header
string[] joint_names
float64[] commanded
float64[] measured
Limits limits
"""
LIMITS_DEFINITION = 'float64 lower\nfloat64 upper\n'


def test_msg_path_with_a_custom_type(tmp_path):
    """A Humble bag of a custom type: no definition anywhere until --msg-path gives it."""
    from mcap_ros2._dynamic import serialize_dynamic
    servo = 'my_robot_msgs/msg/ServoFeedback'
    text = (SERVO_DEFINITION + '=' * 80 + '\nMSG: std_msgs/Header\n'
            + bf.definition(bf.jazzy_store(), 'std_msgs/msg/Header') + '=' * 80
            + '\nMSG: my_robot_msgs/Limits\n' + LIMITS_DEFINITION)
    encode = serialize_dynamic(servo, text)[servo]
    stamps = bf.T0_NS + bf.MEASURED_PERIOD_NS * np.arange(300, dtype=np.int64)
    seconds = (stamps - bf.T0_NS) * 1e-9
    commanded = bf.reference_position(seconds)[:, :2]
    error = bf.tracking_error(seconds)[:, :2]
    messages = [(int(ns), bytes(encode({
        'header': bf.header(ns), 'joint_names': ['hip', 'knee'],
        'commanded': list(commanded[k]), 'measured': list(commanded[k] - error[k]),
        'limits': {'lower': -1.0, 'upper': 1.0}}))) for k, ns in enumerate(stamps)]
    bag = bf.write_humble_sqlite(tmp_path / 'servo_bag', [bf.Topic('/servo', servo, messages)])
    folder = tmp_path / 'src' / 'my_robot_msgs' / 'msg'
    folder.mkdir(parents=True)
    (folder / 'ServoFeedback.msg').write_text(SERVO_DEFINITION)
    (folder / 'Limits.msg').write_text(LIMITS_DEFINITION)
    with pytest.raises(BagError, match='my_robot_msgs/msg/ServoFeedback.*--msg-path'):
        evaluate_bag(bag, reference='/servo:commanded', measured='/servo:measured')
    evaluation = evaluate_bag(bag, reference='/servo:commanded', measured='/servo:measured',
                              msg_path=[str(tmp_path / 'src')])
    assert list(evaluation.result.signals) == ['hip', 'knee']  # names from joint_names
    assert evaluation.settings['matching'] == 'name'
    assert_allclose(evaluation.aligned.error, error, rtol=0, atol=1e-15)
    assert evaluation.topics['measured']['decoder'] == 'numpy'
    assert main(['evaluate', str(bag), '--reference', '/servo:commanded', '--measured',
                 '/servo:measured', '--msg-path', str(tmp_path / 'src')]) == 0


# --- the smaller points -----------------------------------------------------------------------

@pytest.fixture(scope='module')
def setpoint_bag(tmp_path_factory):
    scenario = bf.setpoint_scenario(samples=300)
    bag = bf.write_rosbags_bag(tmp_path_factory.mktemp('small') / 'sp',
                               [scenario.reference, scenario.measured])
    return bag, scenario


def test_velocity_field_keeps_names_and_unit(tmp_path):
    scenario = bf.setpoint_scenario(samples=300)
    speed = np.linspace(0.0, 1.0, len(scenario.measured.messages))
    measured = bf.Topic('/joint_states', bf.JOINT_STATE, [
        (ns, dict(m, velocity=[float(speed[k])] * 3))
        for k, (ns, m) in enumerate(scenario.measured.messages)])
    targets = bf.Topic('/velocity_targets', bf.JOINT_STATE, [
        (ns, dict(m, velocity=[0.5] * 3)) for ns, m in scenario.reference.messages])
    bag = bf.write_rosbags_bag(tmp_path / 'vel', [targets, measured])
    evaluation = evaluate_bag(bag, reference='/velocity_targets:velocity',
                              measured='/joint_states:velocity')
    assert list(evaluation.result.signals) == list(bf.JOINTS)
    assert evaluation.settings['matching'] == 'name'
    assert {s.unit for s in evaluation.result.signals.values()} == {'rad/s'}
    assert_allclose(evaluation.aligned.error[:, 0], 0.5 - speed[scenario.evaluated],
                    rtol=0, atol=1e-15)


def test_all_nan_effort_is_no_effort(tmp_path):
    scenario = bf.setpoint_scenario(samples=300)
    measured = bf.Topic('/joint_states', bf.JOINT_STATE, [
        (ns, dict(m, effort=[float('nan')] * 3)) for ns, m in scenario.measured.messages])
    bag = bf.write_rosbags_bag(tmp_path / 'nan_effort', [scenario.reference, measured])
    evaluation = evaluate_bag(bag, reference='/position_setpoints', measured='/joint_states')
    assert evaluation.result.chattering == {} and 'effort' not in evaluation.topics
    effort_notices = [n for n in evaluation.notices if 'effort' in n or 'chattering' in n]
    assert len(effort_notices) == 1 and 'no chattering index' in effort_notices[0]
    assert 'effort:' not in format_report(evaluation)


def test_nan_positions_are_counted(tmp_path):
    scenario = bf.setpoint_scenario(samples=300)
    messages = []
    for k, (ns, m) in enumerate(scenario.measured.messages):
        if k % 50 == 10:
            m = dict(m, position=[m['position'][0], float('nan'), m['position'][2]])
        messages.append((ns, m))
    bag = bf.write_rosbags_bag(tmp_path / 'nan_pos', [
        scenario.reference, bf.Topic('/joint_states', bf.JOINT_STATE, messages)])
    evaluation = evaluate_bag(bag, reference='/position_setpoints', measured='/joint_states')
    dropped = sum(1 for k in range(300) if k % 50 == 10 and scenario.evaluated[k])
    assert evaluation.settings['nan_left_out'] == {'elbow': dropped}
    assert evaluation.result.signals['elbow'].samples == np.count_nonzero(
        scenario.evaluated) - dropped
    assert evaluation.result.signals['shoulder'].samples == np.count_nonzero(scenario.evaluated)
    assert any(f'{dropped} of elbow' in n for n in evaluation.notices)
    assert f'NaN values left out: {dropped} of elbow' in format_report(evaluation)


def test_topic_option_on_a_joint_state_says_what_it_expects(setpoint_bag, capsys):
    bag, _ = setpoint_bag
    with pytest.raises(UsageError, match='--topic takes a topic that carries both'):
        evaluate_bag(bag, topic='/joint_states')
    assert main(['evaluate', str(bag), '--topic', '/joint_states']) == 2
    error = capsys.readouterr().err
    assert 'JointTrajectoryControllerState' in error and '--reference and --measured' in error


def test_list_topics_keeps_whole_reasons_when_piped(tmp_path, capsys):
    scenario = bf.setpoint_scenario(samples=20)
    secret = bf.Topic('/secret_states', 'my_robot_msgs/msg/SecretState',
                      [(ns, b'\x00\x01\x00\x00' + bytes(8)) for ns, _ in
                       scenario.measured.messages[:5]])
    bag = bf.write_humble_sqlite(tmp_path / 'humble', [scenario.measured, secret])
    assert main(['evaluate', str(bag), '--list-topics']) == 0
    line = next(row for row in capsys.readouterr().out.splitlines()
                if row.startswith('/secret_states'))
    assert line.endswith('(DIR/<package>/msg/<Type>.msg)') and '…' not in line


def test_magic_only_mcap_and_json_into_a_missing_folder(setpoint_bag, tmp_path, capsys):
    magic = tmp_path / 'empty.mcap'
    magic.write_bytes(b'\x89MCAP0\r\n')
    assert main(['evaluate', str(magic), '--reference', '/a', '--measured', '/b']) == 1
    error = capsys.readouterr().err.strip()
    assert 'holds no mcap records' in error and 'internal error' not in error
    assert '\n' not in error
    bag, _ = setpoint_bag
    target = tmp_path / 'missing' / 'm.json'
    assert main(['evaluate', str(bag), '--reference', '/position_setpoints', '--measured',
                 '/joint_states', '--json', str(target)]) == 2  # usage: an output path
    error = capsys.readouterr().err.strip()
    assert '--json' in error and 'does not exist' in error and 'internal error' not in error


def test_memory_stays_below_the_scored_bytes(tmp_path):
    """Streaming: what the evaluation allocates stays below 1.5x the scored topics' bytes."""
    import tracemalloc
    from mcap.writer import CompressionType, Writer as McapWriter
    from mcap_ros2._dynamic import serialize_dynamic
    names = [f'joint_{j}' for j in range(6)]
    encode = serialize_dynamic(bf.JOINT_STATE, bf.definition(bf.jazzy_store(),
                                                             bf.JOINT_STATE))[bf.JOINT_STATE]
    template = bf.joint_state(bf.T0_NS, names, np.full(6, 1.5), np.zeros(6), np.ones(6))
    payload = bytearray(encode(template))
    position_at = bytes(payload).index(np.full(6, 1.5).tobytes())  # where the values sit
    count, scored = 60_000, 0
    path = tmp_path / 'long' / 'run.mcap'
    path.parent.mkdir()
    with open(path, 'wb') as stream:
        writer = McapWriter(stream, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library='flexarm-test')
        schema = writer.register_schema(bf.JOINT_STATE, 'ros2msg', bf.definition(
            bf.jazzy_store(), bf.JOINT_STATE).encode())
        channels = [writer.register_channel(t, 'cdr', schema)
                    for t in ('/joint_states', '/position_setpoints')]
        for k in range(count):
            ns = bf.T0_NS + k * bf.MEASURED_PERIOD_NS
            payload[4:8] = (ns // 1_000_000_000).to_bytes(4, 'little')  # after the CDR header
            payload[8:12] = (ns % 1_000_000_000).to_bytes(4, 'little')
            payload[position_at:position_at + 48] = np.full(6, np.sin(k * 1e-3)).tobytes()
            for channel in (channels[:1] if k % 10 else channels):
                writer.add_message(channel, log_time=ns, data=bytes(payload), publish_time=ns)
                scored += len(payload)
        writer.finish()
    evaluate_bag(path, reference='/position_setpoints', measured='/joint_states')  # warm-up
    tracemalloc.start()
    try:
        evaluation = evaluate_bag(path, reference='/position_setpoints', measured='/joint_states')
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert evaluation.result.samples == count
    assert peak < 1.5 * scored, f'peak {peak / 2**20:.1f} MiB for {scored / 2**20:.1f} MiB'
