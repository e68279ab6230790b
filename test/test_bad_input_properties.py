"""
Property-based bad-input tests (hypothesis) of the decoders, params files and bag readers.

The CDR decoders, the params-file loader and the bag readers take any bytes and either
decode or refuse with their own one-line error.

Deterministic: ``derandomize=True`` (the examples follow from the test, not from a seed
or a database), bounded ``max_examples``, ``deadline=None`` (no flakiness under load).
Shrunk examples hypothesis once found are kept as ``@example`` regression cases.
"""

import math
import os
import shutil
import tempfile

import bag_fixtures as bf
from hypothesis import example, given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
from rosbags.typesys import get_typestore, Stores
import yaml

from flexarm_control.evaluation.bag_source import BagSource
from flexarm_control.evaluation.cdr_decode import decode_fixed, LayoutError, trace_layout
from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.joint_series import read_joint_series
from flexarm_control.params_file import parse_params_text, ParamsFileError, scalar_value
from flexarm_control.ros_interface.wire_format import (
    decode_float64, decode_float64_multi_array, decode_joint_command, decode_joint_state,
    decode_named_values, encode_joint_command, encode_joint_state, encode_named_values,
    JointStateDecoder, WireFormatError)
from flexarm_control.evaluation.bag_source import RawMessages

FAST = settings(max_examples=150, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(FAST, max_examples=40)  # each example writes files or parses through rcl

names = st.lists(st.text(st.characters(codec='utf-8', exclude_characters='\x00'),
                         max_size=8), max_size=4)
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


def _same(a, b):
    return len(a) == len(b) and all(x == y or (math.isnan(x) and math.isnan(y))
                                    for x, y in zip(a, b))


# -- the CDR decoders of the nodes (wire_format) -------------------------------------------

DECODERS = [decode_joint_state, decode_joint_command, decode_named_values,
            decode_float64_multi_array, decode_float64, JointStateDecoder().decode]


@FAST
@given(data=st.binary(max_size=200), which=st.sampled_from(range(len(DECODERS))))
@example(data=b'\x00\x01\x00\x00' + b'\xff' * 12, which=0)  # a huge name count
@example(data=b'\x00\x01\x00\x00', which=4)  # the header alone
def test_any_bytes_decode_or_raise_wire_format_error(data, which):
    try:
        DECODERS[which](data)
    except WireFormatError as exc:
        assert str(exc) and '\n' not in str(exc)


@FAST
@given(sec=st.integers(-2 ** 31, 2 ** 31 - 1), nanosec=st.integers(0, 2 ** 32 - 1),
       names=names, data=st.data())
def test_joint_state_round_trip(sec, nanosec, names, data):
    n = len(names)
    position = data.draw(st.lists(floats, min_size=n, max_size=n))
    velocity = data.draw(st.sampled_from([[], position]))
    effort = data.draw(st.lists(floats, min_size=n, max_size=n) | st.just([]))
    encoded = encode_joint_state(sec, nanosec, names, position, velocity, effort)
    for decode in (decode_joint_state, JointStateDecoder().decode):
        sample = decode(encoded)
        assert (sample.sec, sample.nanosec) == (sec, nanosec)
        assert list(sample.names) == names
        assert _same(sample.position, position) and _same(sample.velocity, velocity)
        assert _same(sample.effort, effort)


@FAST
@given(names=names, cut=st.integers(0, 400), flip=st.integers(0, 400),
       bit=st.integers(0, 7))
def test_damaged_messages_decode_or_raise_wire_format_error(names, cut, flip, bit):
    good = [encode_joint_state(1, 2, names, [1.0] * len(names)),
            encode_joint_command(1, 2, 'joint1', 0.5, 1, 2),
            encode_named_values(1, 2, names, [2.0] * len(names))]
    decoder = JointStateDecoder()
    decoder.decode(good[0])  # it learns the layout: the damaged one must not fool it
    for payload, decode in zip(good, (decoder.decode, decode_joint_command,
                                      decode_named_values)):
        damaged = bytearray(payload[:cut % (len(payload) + 1)])
        if damaged:
            damaged[flip % len(damaged)] ^= 1 << bit
        try:
            decode(bytes(damaged))
        except WireFormatError:
            pass


# -- the evaluator's numpy CDR fast path (cdr_decode) -----------------------------------------

STORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = 'sensor_msgs/msg/JointState'
FIELDS = dict(STORE.fielddefs)


def _joint_state_bytes(names, position, frame):
    types = STORE.types
    message = types[JOINT_STATE](
        header=types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=3, nanosec=4), frame_id=frame),
        name=list(names), position=np.asarray(position, dtype=float),
        velocity=np.zeros(0), effort=np.zeros(0))
    return bytes(STORE.serialize_cdr(message, JOINT_STATE))


@FAST
@given(names=names, frame=st.text(max_size=5), cut=st.integers(0, 300),
       flip=st.integers(0, 300), bit=st.integers(0, 7))
def test_fast_path_refuses_or_equals_rosbags(names, frame, cut, flip, bit):
    payload = bytearray(_joint_state_bytes(names, [0.5] * len(names), frame))
    payload = payload[:max(4, cut % (len(payload) + 1))]
    payload[flip % len(payload)] ^= 1 << bit
    payload = bytes(payload)
    try:
        layout = trace_layout(payload, JOINT_STATE, FIELDS)
    except LayoutError:
        return
    try:
        message = STORE.deserialize_cdr(payload, JOINT_STATE)
    except Exception:  # rosbags refuses bytes the layout tracer took: nothing to compare
        return
    raw = RawMessages('/joint_states', JOINT_STATE, np.zeros(1, dtype=np.int64),
                      np.frombuffer(payload, dtype=np.uint8)[None, :])
    columns = decode_fixed(raw, FIELDS, layout)
    position = columns.numeric('position').reshape(-1)
    assert _same(position.tolist(), np.asarray(message.position, dtype=float).tolist())
    assert columns.numeric('header.stamp.sec').reshape(-1)[0] == message.header.stamp.sec


# -- the params-file loader ----------------------------------------------------------------

def _rcl_accepts(text):
    from rclpy.utilities import remove_ros_args
    with tempfile.NamedTemporaryFile('wb', suffix='.yaml', delete=False) as f:
        f.write(text.encode('utf-8'))
    try:
        remove_ros_args(['x', '--ros-args', '--params-file', f.name])
        return True
    except Exception:
        return False
    finally:
        os.unlink(f.name)


@FAST
@given(text=st.text(max_size=120))
@example(text='n:\n  ros__parameters:\n    a: 99999999999999999999999\n')  # not octal
@example(text='n:\n  ros__parameters:\n    a: &x 1\n    b: *x\n')
@example(text='\t')
def test_any_text_loads_or_is_one_line_naming_the_file(text):
    try:
        parse_params_text(text, 'p.yaml')
    except ParamsFileError as exc:
        message = str(exc)
        assert message.startswith('params file p.yaml: ') and '\n' not in message


scalars = st.one_of(st.booleans(), st.integers(-2 ** 70, 2 ** 70), floats,
                    st.text(max_size=6), st.none(),
                    st.sampled_from(['yes', 'Off', '0x1F', '010', '09', '1e3', '.inf', '~',
                                     '', '1_000', '-0', '+.NaN', '1e999']))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=3) | st.dictionaries(
    st.sampled_from(['a', 'b', 'kp', 'gains', 'ros__parameters', '5']), inner, max_size=3),
    max_leaves=8)
documents = st.one_of(
    values,
    st.dictionaries(st.sampled_from(['/**', 'node', 'ns', '/ns/node']), st.one_of(
        values, st.fixed_dictionaries({'ros__parameters': values})), max_size=2))


@SLOW
@given(document=documents, flow=st.booleans())
@example(document={'n': {'ros__parameters': {'a': [{'b': 1}]}}}, flow=True)  # rcl drops it
@example(document=5, flow=False)  # rcl: nothing set, silently
@example(document={'n': {'ros__parameters': {'a': [1, 2.5]}}}, flow=True)
@example(document={'n': {'ros__parameters': {'a': ['09', 1]}}}, flow=False)
def test_loader_is_at_least_as_strict_as_rcl(document, flow):
    """Whatever rcl refuses, the loader refuses first, with its own one line."""
    text = yaml.safe_dump(document, default_flow_style=flow, allow_unicode=True)
    try:
        parse_params_text(text, 'p.yaml')
        ours = True
    except ParamsFileError:
        ours = False
    if ours:
        assert _rcl_accepts(text), text


def test_scalars_are_typed_as_rcl_types_them():
    texts = ('yes', 'Off', 'y', '1', '010', '0x1f', '09', '1e3', '.inf', '1_000', '~', 'null')
    assert [scalar_value(t, False) for t in texts] == \
        [True, False, True, 1, 8, 31, 9.0, 1000.0, math.inf, '1_000', '~', 'null']
    assert scalar_value('1', True) == '1' and scalar_value('1e999', False) == '1e999'


# -- the bag readers -------------------------------------------------------------------------

@pytest.fixture(scope='module')
def small_bag(tmp_path_factory):
    scenario = bf.setpoint_scenario(samples=40)
    return bf.write_rosbags_bag(tmp_path_factory.mktemp('fuzz') / 'bag',
                                [scenario.reference, scenario.measured])


def _read(path):
    """Open and read a bag as the evaluator does; return None or the BagError text."""
    try:
        with BagSource(path) as source:
            for topic in source.topics:
                read_joint_series(source, topic)
    except BagError as exc:
        assert '\n' not in str(exc)
        return str(exc)
    return None


metadata_values = st.one_of(scalars, st.lists(scalars, max_size=2),
                            st.dictionaries(st.sampled_from(['name', 'nanoseconds', 'x']),
                                            scalars, max_size=2))
FIELD_NAMES = ['version', 'storage_identifier', 'relative_file_paths', 'ros_distro',
               'compression_format', 'compression_mode', 'message_count',
               'topics_with_message_count', 'duration', 'files', 'starting_time']


@SLOW
@given(field=st.sampled_from(FIELD_NAMES), value=metadata_values)
@example(field='topics_with_message_count', value=5)
@example(field='relative_file_paths', value=7)
@example(field='version', value='abc')
def test_damaged_metadata_is_one_bag_error(small_bag, field, value):
    with tempfile.TemporaryDirectory() as tmp:
        bag = shutil.copytree(small_bag, os.path.join(tmp, 'bag'))
        meta = os.path.join(bag, 'metadata.yaml')
        with open(meta) as f:
            doc = yaml.safe_load(f)
        doc['rosbag2_bagfile_information'][field] = value
        with open(meta, 'w') as f:
            yaml.safe_dump(doc, f)
        error = _read(bag)
    if error is not None:
        assert 'Error' not in error.split(':')[0]  # no Python exception names


@SLOW
@given(data=st.binary(max_size=300))
@example(data=b'\x00\xff\xfe')
def test_metadata_of_any_bytes_is_one_bag_error(small_bag, data):
    with tempfile.TemporaryDirectory() as tmp:
        bag = shutil.copytree(small_bag, os.path.join(tmp, 'bag'))
        with open(os.path.join(bag, 'metadata.yaml'), 'wb') as f:
            f.write(data)
        assert _read(bag) is not None  # nothing in it is a bag's metadata


@SLOW
@given(cut=st.floats(0.0, 1.0), flip=st.integers(0, 10 ** 6), bit=st.integers(0, 7))
def test_damaged_storage_file_is_one_bag_error(small_bag, cut, flip, bit):
    (mcap,) = [p for p in os.listdir(small_bag) if p.endswith('.mcap')]
    with open(os.path.join(small_bag, mcap), 'rb') as f:
        data = bytearray(f.read())
    data = data[:int(len(data) * cut)]
    if data:
        data[flip % len(data)] ^= 1 << bit
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, 'cut.mcap')
        with open(path, 'wb') as f:
            f.write(bytes(data))
        _read(path)
