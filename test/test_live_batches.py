"""The live evaluator's batches: decoded and scored at once, as one message at a time."""

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

import bag_fixtures as bf
from flexarm_control.evaluation.bag_source import open_bag
from flexarm_control.evaluation.joint_state_batch import decode_joint_states, JointStateRun
from flexarm_control.evaluation.pipeline import evaluate_bag
from flexarm_control.evaluation.streaming_metrics import (
    _Decimated, CausalChattering, RunningStats, StampGaps, StreamingEvaluator)
from flexarm_control.evaluation.typestore import flexarm_typestore
from flexarm_control.ros_interface.wire_format import (
    decode_joint_state, encode_joint_state, WireFormatError)
from flexarm_control.timing import stamp_to_ns

KEYS = ('max', 'rms', 'ei', 'mean', 'std')


# -- decoding ---------------------------------------------------------------------------------

def _big_endian(sec, nanosec, names, position, velocity, effort):
    store = flexarm_typestore()
    t = store.types
    msg = t['sensor_msgs/msg/JointState'](
        header=t['std_msgs/msg/Header'](stamp=t['builtin_interfaces/msg/Time'](
            sec=sec, nanosec=nanosec), frame_id='be'), name=list(names),
        position=np.asarray(position, dtype=float), velocity=np.asarray(velocity, dtype=float),
        effort=np.asarray(effort, dtype=float))
    return bytes(store.serialize_cdr(msg, 'sensor_msgs/msg/JointState', little_endian=False))


def _mixed_payloads():
    rng = np.random.default_rng(3)
    names = ('a', 'b', 'c')
    out = [encode_joint_state(1, k, names, rng.normal(size=3), (), rng.normal(size=3))
           for k in range(40)]
    out.append(b'\x00\x01\x00\x00\x01')                                   # truncated
    out += [encode_joint_state(2, k, ('b', 'a', 'x'), rng.normal(size=3), (),
                               rng.normal(size=3)) for k in range(5)]     # same size
    out.append(encode_joint_state(3, 0, names, rng.normal(size=3)) + b'\x00' * 8)  # padded
    out += [encode_joint_state(3, k, names, rng.normal(size=3)) for k in range(1, 6)]
    out += [_big_endian(4, k, names, rng.normal(size=3), [0.5] * 3, ()) for k in range(7)]
    out.append(b'\x00\x07' + out[0][2:])                                   # bad header
    out += [encode_joint_state(5, k, names, [np.nan, np.inf, -1.0], (), [1.0, 2.0, 3.0])
            for k in range(3)]
    out.append(encode_joint_state(6, 0, ('only',), [1.0]))
    return out


def test_batch_decoding_gives_what_one_message_at_a_time_gives():
    payloads = _mixed_payloads()
    items = decode_joint_states(payloads)
    k = 0
    for item in items:
        if isinstance(item, WireFormatError):
            with pytest.raises(WireFormatError):
                decode_joint_state(payloads[k])
            k += 1
            continue
        assert isinstance(item, JointStateRun)
        for row in range(len(item)):
            expected = decode_joint_state(payloads[k])
            assert item.names == expected.names
            assert item.stamps_ns[row] == stamp_to_ns(expected.sec, expected.nanosec)
            for field in ('position', 'velocity', 'effort'):
                assert_array_equal(getattr(item, field)[row], getattr(expected, field))
            k += 1
    assert k == len(payloads)
    # The runs of one layout are decoded together, not one by one.
    runs = [len(i) for i in items if not isinstance(i, Exception)]
    assert runs[:2] == [40, 5]
    assert sum(isinstance(i, WireFormatError) for i in items) == 2


def test_a_run_ends_where_the_names_change_within_one_size():
    first = encode_joint_state(0, 1, ('a', 'b'), [1.0, 2.0])
    other = encode_joint_state(0, 2, ('b', 'a'), [3.0, 4.0])
    assert len(first) == len(other)
    items = decode_joint_states([first, first, other, first])
    assert [(i.names, len(i)) for i in items] == [
        (('a', 'b'), 2), (('b', 'a'), 1), (('a', 'b'), 1)]


# -- running statistics in batches ----------------------------------------------------------

def test_batched_statistics_equal_one_sample_at_a_time():
    rng = np.random.default_rng(5)
    e = rng.normal(3.0, 1e-3, size=5000)  # a mean far from zero: the update must hold it
    one, batched = RunningStats(), RunningStats()
    for value in e.tolist():
        one.add(value)
    for chunk in np.array_split(e, [1, 7, 300, 301, 4000]):
        batched.add_batch(chunk)
    for key in KEYS:
        assert_allclose(getattr(batched.stats('rad'), key), getattr(one.stats('rad'), key),
                        rtol=1e-12)
    assert batched.count == one.count == e.size


def test_batched_chattering_equals_one_sample_at_a_time():
    rng = np.random.default_rng(6)
    u = rng.normal(size=2000)
    u[[3, 100, 1500]] = np.nan
    times = np.arange(u.size, dtype=np.int64) * 1_000_000
    one, batched = CausalChattering(20.0), CausalChattering(20.0)
    for t, value in zip(times.tolist(), u.tolist()):
        one.add(t, value)
    for part in np.array_split(np.arange(u.size), [10, 65, 66, 900]):
        batched.add_batch(times[part], u[part])
    assert batched.count == one.count
    assert_allclose(batched.value(), one.value(), rtol=1e-12)


@pytest.mark.parametrize('limit', [2, 7, 64])
def test_batched_decimation_keeps_the_samples_one_at_a_time_keeps(limit):
    rng = np.random.default_rng(limit)
    times = np.arange(1000, dtype=np.int64)
    rows = rng.normal(size=(1000, 2))
    one, batched = _Decimated(limit), _Decimated(limit)
    for t, row in zip(times.tolist(), rows):
        one.add(t, row)
    cuts = np.sort(rng.choice(np.arange(1, 1000), size=30, replace=False))
    for part in np.split(np.arange(1000), cuts):
        batched.add_batch(times[part], rows[part])
    assert batched.times == one.times
    assert_array_equal(np.array(batched.values), np.array(one.values))
    assert (batched.stride, batched.seen) == (one.stride, one.seen)


def test_stamp_gaps_count_the_missing_samples_across_batches():
    stamps = np.arange(0, 200, dtype=np.int64) * 1_000_000
    kept = np.delete(stamps, [50, 51, 52, 120])  # 4 lost
    kept = np.insert(kept, 100, kept[99])        # a repeated stamp is no gap
    whole, parts = StampGaps(), StampGaps()
    whole.add(kept)
    for part in np.array_split(kept, [3, 10, 17, 60, 61, 150]):
        parts.add(part)
    assert whole.lost == parts.lost == 4
    assert whole.sample_step == parts.sample_step == 1_000_000


# -- the streaming evaluator fed in batches --------------------------------------------------

JOINTS = ('a', 'b', 'c')
PERIOD = 1_000_000


def _goal(offsets_ms, values, names=JOINTS):
    return [(int(ms) * PERIOD, list(row), [], [], []) for ms, row in zip(offsets_ms, values)]


def _stream_inputs(n=3000):
    """Measurements (with gaps in the finite values) and goals arriving in between."""
    rng = np.random.default_rng(11)
    t = 10 ** 12 + np.arange(n, dtype=np.int64) * PERIOD
    position = np.sin(np.arange(n)[:, None] * 1e-3 + np.arange(3)) + rng.normal(
        0, 1e-3, size=(n, 3))
    position[5:9, 1] = np.nan
    position[0, 2] = np.nan          # the first state is missing one joint
    position[1700:1705] = np.nan
    effort = np.cos(np.arange(n)[:, None] * 1e-2 + np.arange(3))
    effort[200:210, 0] = np.nan
    goals = {
        # arrives before any measurement, stamped 30 ms later: the first 30 are left out
        0: (int(t[30]), JOINTS, _goal([0, 500, 1500], [[0, 0, 0], [1, 1, 1], [0.5, 0.2, 0.1]])),
        # arrives at 700, stamped in the future (1.2 s): comes into force mid-batch
        700: (int(t[1200]), JOINTS, _goal([0, 400], [[0.3, 0.3, 0.3], [0.0, 0.1, 0.2]])),
        # arrives at 1800 with stamp 0 (on receipt), names only two joints
        1800: (0, ('c', 'a'), _goal([100, 900], [[1.0, 2.0], [0.0, 0.5]])),
        # an empty goal is refused and counted
        2500: (0, JOINTS, []),
    }
    return t, position, effort, goals


def _run(stream, t, position, effort, goals, chunks):
    """Feed one message at a time (chunks None) or in chunks, goals where they arrive."""
    n = t.size
    cuts = sorted(set(goals) | set(chunks or range(n)) | {n})
    start = 0
    for stop in cuts:
        if start in goals:
            stream.add_goal(*goals[start])
        if stop > start:
            if chunks is None:
                for k in range(start, stop):
                    stream.add_measurement(int(t[k]), JOINTS, position[k].tolist(),
                                           effort[k].tolist())
            else:
                stream.add_measurements(t[start:stop], JOINTS, position[start:stop],
                                        effort[start:stop])
        start = stop
    return stream.finish()


def _assert_same(batched, one):
    assert batched.signals.keys() == one.signals.keys()
    for joint, stats in one.signals.items():
        for key in KEYS:
            assert_allclose(getattr(batched.signals[joint], key), getattr(stats, key),
                            rtol=1e-12, atol=1e-15, err_msg=f'{joint}.{key}')
        assert batched.signals[joint].samples == stats.samples
    assert batched.chattering.keys() == one.chattering.keys()
    for joint, value in one.chattering.items():
        assert_allclose(batched.chattering[joint], value, rtol=1e-12)
    assert_array_equal(batched.times, one.times)
    for joint, series in one.error_series.items():
        assert_allclose(batched.error_series[joint], series, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize('options', [{}, {'interp': 'hold'}, {'goal_from': 'reference'}])
def test_batches_score_as_one_message_at_a_time(options):
    t, position, effort, goals = _stream_inputs()
    one = StreamingEvaluator(plot_points=500, **options)
    expected = _run(one, t, position, effort, goals, None)
    rng = np.random.default_rng(2)
    for trial in range(3):
        chunks = np.sort(rng.choice(np.arange(1, t.size), size=25, replace=False)).tolist()
        batched = StreamingEvaluator(plot_points=500, **options)
        result = _run(batched, t, position, effort, goals, chunks)
        _assert_same(result, expected)
        assert (batched.left_out, batched.rejected_goals, batched.measurements) == (
            one.left_out, one.rejected_goals, one.measurements)
    assert (one.rejected_goals, one.left_out) == (1, 30)  # the scenario has these


def test_a_batch_out_of_time_order_is_scored_message_by_message():
    t, position, effort, goals = _stream_inputs()
    t = t.copy()
    t[[300, 301]] = t[[301, 300]]
    one = _run(StreamingEvaluator(), t, position, effort, goals, None)
    batched = _run(StreamingEvaluator(), t, position, effort, goals, [100, 450, 2000])
    _assert_same(batched, one)


def test_batches_of_a_bag_equal_the_offline_evaluation(tmp_path):
    scenario = bf.trajectory_scenario()
    path = tmp_path / 'goals.mcap'
    bf.write_mcap_file(path, [scenario.reference, scenario.measured])
    reference = scenario.reference.name
    offline = evaluate_bag(path, reference=reference, measured='/joint_states').result
    stream = StreamingEvaluator()
    pending = []

    def flush():
        for run in decode_joint_states(pending):
            stream.add_measurements(run.stamps_ns, run.names, run.position)
        pending.clear()
    with open_bag(path) as source:
        decode = source.deserializer(source.topics[reference].msgtype)
        for _, which, payloads in source.ordered_batches([reference, '/joint_states']):
            for w, payload in zip(which.tolist(), payloads):
                if w == 0:
                    flush()
                    m = decode(payload)
                    stream.add_goal(stamp_to_ns(m.header.stamp.sec, m.header.stamp.nanosec),
                                    m.joint_names, [
                                        (int(p.time_from_start.sec) * 10 ** 9
                                         + int(p.time_from_start.nanosec), p.positions,
                                         p.velocities, p.effort, p.accelerations)
                                        for p in m.points])
                else:
                    pending.append(payload)
                    if len(pending) == 64:
                        flush()
    flush()
    live = stream.finish()
    assert stream.goals == 2
    for joint in bf.JOINTS:
        for key in KEYS:
            assert_allclose(getattr(live.signals[joint], key),
                            getattr(offline.signals[joint], key), rtol=1e-9, atol=1e-15)
        assert live.signals[joint].samples == offline.signals[joint].samples


def _feed_named(stream, t, rows, goals, chunks):
    """Feed ``rows`` (names, position, effort) one at a time or in chunks of one layout."""
    cuts = set(goals) | set(chunks or range(t.size)) | {t.size}
    cuts |= {k for k in range(1, t.size) if rows[k][0] != rows[k - 1][0]}
    start = 0
    for stop in sorted(cuts):
        if start in goals:
            stream.add_goal(*goals[start])
        if stop > start:
            if chunks is None:
                for k in range(start, stop):
                    stream.add_measurement(int(t[k]), *rows[k])
            else:
                stream.add_measurements(t[start:stop], rows[start][0],
                                        np.array([r[1] for r in rows[start:stop]]),
                                        np.array([r[2] for r in rows[start:stop]]))
        start = stop
    return stream.finish()


@pytest.mark.parametrize('chunks', [None, [64, 700, 1000, 1004, 1500, 2200]])
@pytest.mark.parametrize('setpoints', [False, True])
def test_each_measurement_is_read_by_its_own_joint_names(chunks, setpoints):
    # A publisher that reorders its joints now and then, and leaves joint b out of ten
    # messages: each message is read by its names (the absent joint is NaN there, as the
    # offline merge of a bag has it), never by the first message's columns.
    t, position, effort, goals = _stream_inputs()
    if setpoints:
        goals = {}
    order = ('c', 'a', 'b')
    swap = [JOINTS.index(n) for n in order]
    rows, absent = [], np.zeros(t.size, dtype=bool)
    for k in range(t.size):
        if 1000 <= k < 1010:
            rows.append((('a', 'c'), position[k, [0, 2]], effort[k, [0, 2]]))
            absent[k] = True
        elif k % 3 == 1:
            rows.append((order, position[k, swap], effort[k, swap]))
        else:
            rows.append((JOINTS, position[k], effort[k]))
    expected_position, expected_effort = position.copy(), effort.copy()
    expected_position[absent, 1] = np.nan
    expected_effort[absent, 1] = np.nan
    plain = [(JOINTS, p, e) for p, e in zip(expected_position, expected_effort)]
    one, named = StreamingEvaluator(plot_points=500), StreamingEvaluator(plot_points=500)
    if setpoints:
        for stream in (one, named):
            for k in range(0, t.size, 50):
                stream.add_setpoint(int(t[k]), JOINTS, [0.1, 0.2, 0.3])
    expected = _feed_named(one, t, plain, goals, None)
    result = _feed_named(named, t, rows, goals, chunks)
    _assert_same(result, expected)
    assert result.signals['b'].samples == expected.signals['b'].samples
    assert result.signals['a'].samples > result.signals['b'].samples
    assert named.measurements == one.measurements == t.size


# -- the live session's buffer ---------------------------------------------------------------

def test_live_session_buffers_decodes_and_scores_as_the_stream_would(context):
    # The callbacks called directly (no graph traffic): batches of 7, a malformed message,
    # one with two values for three names, and a gap of 3 lost samples in the stamps.
    from rclpy.parameter import Parameter
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from flexarm_control.nodes.evaluator import Evaluator
    evaluator = Evaluator(context=context, parameter_overrides=[
        Parameter('mode', value='live'), Parameter('batch_size', value=7),
        Parameter('metrics_rate', value=0.0), Parameter('exit_when_done', value=False)])
    try:
        live = evaluator.live
        goal = JointTrajectory(joint_names=list(JOINTS))
        for ms, value in ((0, 0.0), (300, 1.0)):
            point = JointTrajectoryPoint(positions=[value, -value, 0.5 * value])
            point.time_from_start.nanosec = ms * PERIOD
            goal.points.append(point)
        live._on_trajectory(goal)
        expected = StreamingEvaluator()
        expected.add_goal(0, JOINTS, [(0, [0.0, 0.0, 0.0], [], [], []),
                                      (300 * PERIOD, [1.0, -1.0, 0.5], [], [], [])])
        rng = np.random.default_rng(8)
        for k in [i for i in range(200) if i not in (50, 51, 52)]:
            position = rng.normal(size=3)
            effort = rng.normal(size=3)
            live._on_measured(encode_joint_state(0, k * PERIOD, JOINTS, position, (), effort))
            expected.add_measurement(k * PERIOD, JOINTS, position, effort)
            if k == 100:
                live._on_measured(b'\x00\x01\x00')
                live._on_measured(encode_joint_state(0, k * PERIOD, JOINTS, [1.0, 2.0]))
        live._finish('test')
        _assert_same(live.result, expected.finish())
        assert live.rejected == 2
        assert live.lost_estimate == 3
        assert live.stream.measurements == expected.measurements == 197
        assert live._pending == []
    finally:
        evaluator.destroy_node()


def test_chattering_without_a_filter_holds_a_bounded_window():
    # A cut-off above Nyquist (1 kHz samples, 600 Hz): no index, and no growing buffer.
    chattering = CausalChattering(600.0, learn=64)
    times = np.arange(5000, dtype=np.int64) * 1_000_000
    chattering.add_batch(times, np.sin(np.arange(5000) * 0.1))
    assert chattering.value() is None
    assert 'Nyquist' in chattering.problem
    assert len(chattering._times) <= 64
