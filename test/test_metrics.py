"""Tests of the ROS-free evaluation package (metrics, path error, reports)."""

import json
import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from flexarm_control.evaluation import (chattering_index, EI_MAX_RATIO, error_in_steps,
                                        error_statistics, evaluate_tracking, format_table,
                                        plot_tracking, signed_path_distance, write_csv,
                                        write_json, write_markdown)

LINK_LENGTH = 0.33


def scara_fk(q):
    """Planar 2-link forward kinematics with 0.33 m links."""
    q = np.asarray(q, dtype=float)
    q1, q2 = q[:, 0], q[:, 1]
    return np.column_stack([
        LINK_LENGTH * np.cos(q1) + LINK_LENGTH * np.cos(q1 + q2),
        LINK_LENGTH * np.sin(q1) + LINK_LENGTH * np.sin(q1 + q2),
    ])


def brute_force_signed_distance(points, polyline, closed=False):
    """Compute the signed distance by brute force: every point against every segment."""
    vertices = np.asarray(polyline, dtype=float)
    count = len(vertices)
    a = np.arange(count if closed else count - 1)
    b = (a + 1) % count
    delta = vertices[b] - vertices[a]
    unit = delta / np.linalg.norm(delta, axis=1)[:, None]
    vertex_tangent = np.zeros_like(vertices)
    np.add.at(vertex_tangent, a, unit)
    np.add.at(vertex_tangent, b, unit)
    result = np.empty(len(points))
    for n, point in enumerate(np.asarray(points, dtype=float)):
        # Every segment at once (numpy over segments); the first nearest one wins.
        t = np.clip(np.einsum('ij,ij->i', point - vertices[a], delta)
                    / np.einsum('ij,ij->i', delta, delta), 0.0, 1.0)
        foot = np.where((t == 1.0)[:, None], vertices[b], vertices[a] + t[:, None] * delta)
        distance = np.linalg.norm(point - foot, axis=1)
        s = int(np.argmin(distance))
        tangent = unit[s] if 0.0 < t[s] < 1.0 else vertex_tangent[a[s] if t[s] == 0.0
                                                                  else b[s]]
        offset = point - foot[s]
        cross = tangent[0] * offset[1] - tangent[1] * offset[0]
        result[n] = np.sign(cross) * distance[s]
    return result


# --------------------------------------------------------------------------- metrics

def test_two_sample_statistics_by_hand():
    stats = error_statistics([3.0, -4.0], 'rad')
    assert_allclose(stats.max, 4.0, rtol=0, atol=1e-15)
    assert_allclose(stats.rms, math.sqrt(12.5), rtol=1e-15)
    assert_allclose(stats.ei, 3.5 + 3 * 0.5, rtol=1e-15)
    assert_allclose(stats.mean, -0.5, rtol=1e-15)
    assert_allclose(stats.std, 3.5, rtol=1e-15)  # population std of [3, -4]
    assert stats.unit == 'rad' and stats.samples == 2
    assert stats.to_dict() == {'max': 4.0, 'rms': stats.rms, 'ei': 5.0, 'mean': -0.5,
                               'std': 3.5, 'unit': 'rad', 'samples': 2}


def test_sine_over_whole_periods():
    amplitude = 0.7
    phase = np.linspace(0.0, 2 * np.pi * 5, 100_000, endpoint=False)
    stats = error_statistics(amplitude * np.sin(phase + 0.3), 'rad')
    mean_abs = 2 * amplitude / np.pi
    assert_allclose(stats.rms, amplitude / math.sqrt(2), rtol=1e-9)
    assert_allclose(stats.max, amplitude, rtol=1e-6)
    assert_allclose(stats.ei, mean_abs + 3 * math.sqrt(amplitude ** 2 / 2 - mean_abs ** 2),
                    rtol=1e-6)
    assert_allclose(stats.mean, 0.0, atol=1e-12)


def test_constant_error_and_scale():
    stats = error_statistics(np.full(50, -0.002), 'mm', scale=1000.0)
    assert_allclose([stats.max, stats.rms, stats.ei, stats.mean, stats.std],
                    [2.0, 2.0, 2.0, -2.0, 0.0], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('bad', [[], [1.0, np.nan], [np.inf]])
def test_statistics_reject_empty_and_non_finite(bad):
    with pytest.raises(ValueError):
        error_statistics(bad, 'rad')


def test_error_index_bound_relative_to_max():
    assert EI_MAX_RATIO < 2.0817
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(2000):
        size = int(rng.integers(1, 200))
        kind = rng.integers(0, 3)
        if kind == 0:
            data = rng.normal(size=size)
        elif kind == 1:
            data = rng.exponential(size=size) ** rng.uniform(0.5, 4)
        else:  # two-point samples: the extremal case
            data = np.where(rng.uniform(size=size) < rng.uniform(0.3, 0.95), 1.0, 0.0)
            data[0] = 1.0
        stats = error_statistics(data, 'rad')
        worst = max(worst, stats.ei / stats.max)
        assert stats.ei <= 2.0817 * stats.max
    # The bound is tight: the random two-point samples come close to it.
    assert worst > 2.07
    # Exact extremum p = (1 - 1/sqrt(10)) / 2 approached with many samples.
    p_star = (1 + 1 / math.sqrt(10)) / 2
    data = np.zeros(1_000_000)
    data[: int(round(p_star * data.size))] = 1.0
    assert_allclose(error_statistics(data, 'rad').ei, EI_MAX_RATIO, rtol=1e-6)


def test_error_in_steps():
    assert_allclose(error_in_steps([math.pi * 1e-4, -math.pi * 1e-5]), [10.0, -1.0],
                    rtol=1e-12)
    assert_allclose(error_in_steps(0.01, step=0.001), 10.0, rtol=1e-12)


# --------------------------------------------------------------------------- chattering

def _chatter_signals():
    sample_time = 1e-3
    time = np.arange(0.0, 4.0, sample_time)
    slow = 2.0 * np.sin(2 * np.pi * 1.0 * time)
    fast = 0.05 * np.sin(2 * np.pi * 200.0 * time + 0.4)
    return sample_time, slow, fast


def test_chattering_measures_fast_part_only():
    sample_time, slow, fast = _chatter_signals()
    index = chattering_index(slow + fast, sample_time)
    # Against the sampled fast part (5 samples per period) and the continuous 2a/pi.
    assert_allclose(index, np.mean(np.abs(fast)), rtol=0.02)
    assert_allclose(index, 2 * 0.05 / np.pi, rtol=0.05)
    assert chattering_index(slow, sample_time) < 0.01 * 2.0


def test_chattering_validation():
    sample_time, slow, fast = _chatter_signals()
    with pytest.raises(ValueError, match='Nyquist'):
        chattering_index(slow, sample_time, cutoff_hz=500.0)
    with pytest.raises(ValueError, match='Nyquist'):
        chattering_index(slow, sample_time, cutoff_hz=800.0)
    with pytest.raises(ValueError, match='at least'):
        chattering_index(slow[:5], sample_time)
    with pytest.raises(ValueError):
        chattering_index(slow, -1.0)


# --------------------------------------------------------------------------- path distance

def test_straight_line_left_is_positive():
    line = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    normal_left = np.array([-1.0, 1.0]) / math.sqrt(2)
    base = np.array([[0.3, 0.3], [1.0, 1.0], [1.7, 1.7]])
    d = 0.05
    assert_allclose(signed_path_distance(base + d * normal_left, line), d, rtol=0, atol=1e-15)
    assert_allclose(signed_path_distance(base - d * normal_left, line), -d, rtol=0,
                    atol=1e-15)


def test_circle_ccw_inside_is_left():
    radius, offset = 0.4, 0.01
    angle = np.linspace(0.0, 2 * np.pi, 4001)  # last vertex equals the first: closed
    circle = radius * np.column_stack([np.cos(angle), np.sin(angle)])
    probe = np.linspace(0.0, 2 * np.pi, 777, endpoint=False) + 1e-3
    direction = np.column_stack([np.cos(probe), np.sin(probe)])
    # Dense chords: sagitta R (1 - cos(dθ/2)) ~ 5e-7 m bounds the deviation.
    sagitta = radius * (1 - math.cos(np.pi / 4000))
    inside = signed_path_distance((radius - offset) * direction, circle)
    outside = signed_path_distance((radius + offset) * direction, circle)
    assert_allclose(inside, offset, atol=sagitta + 1e-12, rtol=0)
    assert_allclose(outside, -offset, atol=sagitta + 1e-12, rtol=0)
    # Clockwise travel flips the sign.
    assert_allclose(signed_path_distance((radius - offset) * direction, circle[::-1]),
                    -offset, atol=sagitta + 1e-12, rtol=0)


def test_closed_path_wraps_around():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], dtype=float)
    # Near the closing segment (0,1)->(0,0) travelled downward: x < 0 is right.
    assert_allclose(signed_path_distance([[-0.1, 0.5], [0.1, 0.5]], square), [-0.1, 0.1],
                    atol=1e-15)
    # Open path (last vertex removed): the point is 0.1 from the end vertex, not segment.
    assert_allclose(np.abs(signed_path_distance([[-0.1, 0.5]], square[:-1])),
                    math.hypot(0.1, 0.5), atol=1e-15)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_kd_tree_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    polyline = np.cumsum(rng.normal(scale=0.05, size=(300, 2)), axis=0)
    # A few long jumps so that the exactness fallback is exercised.
    polyline[100:] += 0.5
    polyline[200:] -= [0.8, 0.1]
    lower, upper = polyline.min(axis=0) - 0.2, polyline.max(axis=0) + 0.2
    points = rng.uniform(lower, upper, size=(500, 2))
    points[:50] = polyline[rng.integers(0, 300, 50)] + rng.normal(scale=1e-3, size=(50, 2))
    fast = signed_path_distance(points, polyline, closed=False)
    assert_allclose(fast, brute_force_signed_distance(points, polyline), rtol=0, atol=1e-12)
    closed_fast = signed_path_distance(points, polyline, closed=True)
    assert_allclose(closed_fast, brute_force_signed_distance(points, polyline, closed=True),
                    rtol=0, atol=1e-12)


def test_non_uniform_dense_path_is_exact():
    # Slow start (very dense vertices) and fast middle: stresses the certificate.
    s = np.linspace(0.0, 1.0, 20_000)
    progress = 3 * s ** 2 - 2 * s ** 3
    polyline = np.column_stack([np.cos(3 * progress), np.sin(3 * progress)]) * 0.5
    rng = np.random.default_rng(5)
    points = polyline + rng.normal(scale=2e-3, size=polyline.shape)
    fast = signed_path_distance(points, polyline)
    subset = rng.choice(len(points), 40, replace=False)
    assert_allclose(fast[subset], brute_force_signed_distance(points[subset], polyline),
                    rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- evaluate

def _scara_run(sample_count=3000):
    times = np.arange(sample_count) * 2e-3
    phase = np.clip(times / times[-2], 0.0, 1.0)  # holds still at the very end
    reference = np.column_stack([0.3 + 0.8 * phase, 1.2 - 0.6 * np.sin(np.pi * phase)])
    return times, reference


def test_evaluate_zero_error():
    times, reference = _scara_run()
    effort = np.column_stack([np.sin(times), np.cos(times)])
    result = evaluate_tracking(times, ['j1', 'j2'], reference, reference, effort=effort,
                               forward_kinematics=scara_fk)
    assert set(result.signals) == {'j1', 'j2', 'path'}
    for stats in result.signals.values():
        assert_allclose([stats.max, stats.rms, stats.ei, stats.mean, stats.std], 0.0,
                        atol=1e-12)
    assert result.signals['path'].unit == 'mm' and result.signals['j1'].unit == 'rad'
    assert result.samples == len(times)
    assert set(result.chattering) == {'j1', 'j2'}
    # Slow (0.16 Hz) unit-amplitude efforts: only filter edge effects remain.
    assert all(value < 1e-4 for value in result.chattering.values())


def test_evaluate_constant_offset_and_path_mm():
    times, reference = _scara_run()
    offset = np.array([2e-3, -1e-3])
    measured = reference - offset
    result = evaluate_tracking(times, ['j1', 'j2'], measured, reference,
                               forward_kinematics=scara_fk)
    for j, name in enumerate(['j1', 'j2']):
        stats = result.signals[name]
        assert_allclose([stats.max, stats.rms, stats.ei, stats.mean, stats.std],
                        [abs(offset[j]), abs(offset[j]), abs(offset[j]), offset[j], 0.0],
                        rtol=1e-9, atol=1e-15)
    expected_mm = 1000 * brute_force_signed_distance(
        scara_fk(measured[::150]), scara_fk(reference)[:-1])
    assert_allclose(result.error_series['path'][::150], expected_mm, rtol=0, atol=1e-9)
    # A joint offset of a few mrad at 0.33 m links gives a sub-mm path error.
    assert 0.05 < result.signals['path'].max < 1.5


def test_evaluate_path_error_ignores_timing_lag():
    times, reference = _scara_run()
    lagged = np.vstack([np.repeat(reference[:1], 20, axis=0), reference[:-20]])
    result = evaluate_tracking(times, ['j1', 'j2'], lagged, reference,
                               forward_kinematics=scara_fk)
    assert result.signals['j1'].max > 1e-3
    assert result.signals['path'].max < 1e-3  # mm: only chord error remains


def test_evaluate_window_and_sample_time():
    times, reference = _scara_run()
    measured = reference.copy()
    measured[times < 1.0] += 0.5  # large error outside the window
    result = evaluate_tracking(times, ['a', 'b'], measured, reference, start_time=1.0)
    assert result.samples == int(np.sum(times >= 1.0))
    assert_allclose(result.signals['a'].max, 0.0, atol=1e-15)
    with pytest.raises(ValueError):
        evaluate_tracking(times, ['a', 'b'], measured, reference, start_time=100.0)


# --------------------------------------------------------------------------- report

def _result():
    times, reference = _scara_run()
    rng = np.random.default_rng(3)
    measured = reference + rng.normal(scale=1e-3, size=reference.shape)
    effort = rng.normal(size=reference.shape)
    return times, evaluate_tracking(times, ['shoulder', 'elbow'], measured, reference,
                                    effort=effort, forward_kinematics=scara_fk)


def test_reports_written(tmp_path):
    times, result = _result()
    table = format_table(result, title='run 1')
    for name in ('shoulder', 'elbow', 'path', 'e.i.', 'run 1', 'chattering'):
        assert name in table
    write_csv(result, tmp_path / 'r.csv')
    write_json(result, tmp_path / 'r.json')
    write_markdown(result, tmp_path / 'r.md')
    csv_text = (tmp_path / 'r.csv').read_text(encoding='utf-8')
    assert csv_text.splitlines()[0].startswith('kind,name,unit,max')
    assert 'shoulder' in csv_text and 'chattering' in csv_text
    data = json.loads((tmp_path / 'r.json').read_text(encoding='utf-8'))
    assert set(data) == {'shoulder', 'elbow', 'path', 'chattering_index', 'provenance'}
    assert data['provenance']['numpy_simd']['baseline']  # where the numbers came from
    assert set(data['path']) == {'max', 'rms', 'ei', 'unit', 'mean', 'std'}
    assert_allclose(data['path']['ei'], result.signals['path'].ei, rtol=1e-15)
    assert set(data['chattering_index']) == {'shoulder', 'elbow', 'unit', 'cutoff_hz'}
    assert data['chattering_index']['cutoff_hz'] == 20.0
    markdown = (tmp_path / 'r.md').read_text(encoding='utf-8')
    assert '| path | mm |' in markdown and 'elbow' in markdown


def test_plot_png(tmp_path):
    times, result = _result()
    units = {name: stats.unit for name, stats in result.signals.items()}
    target = tmp_path / 'plot.png'
    plot_tracking(result.times, result.error_series, units,
                  {'shoulder': np.sin(times), 'elbow': np.cos(times)}, 'N·m', target,
                  title='test')
    content = target.read_bytes()
    assert content[:8] == b'\x89PNG\r\n\x1a\n'
    assert len(content) > 10_000
