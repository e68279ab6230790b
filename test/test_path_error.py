"""
The path error's two searches agree: the compiled grid search and the k-d tree search.

``path_error`` searches each point's nearest segment in C (``_nearest_segment.c``) where it
was built, and on a k-d tree of the vertices (scipy.spatial) otherwise. Both must give the
exact minimum over every segment: the 2-D signed distances bit for bit (the same operations
in the same order), the 3-D ones to one rounding (numpy's ``einsum`` sums three products in
another order than the C code: measured 2.8e-16 relative at most). The geometry here is
what breaks a grid: segments much longer than the cells, paths with no extent in one axis,
points far outside the grid or on the vertices themselves.
"""

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

from flexarm_control.evaluation import path_error
from flexarm_control.evaluation.path_error import path_distance, signed_path_distance

needs_compiled = pytest.mark.skipif(
    path_error.BACKEND != 'compiled',
    reason='the path-error extension is not built (no C compiler): the k-d tree search runs')


def kd_tree(function, *args, **kwargs):
    """Run ``function`` with the k-d tree search (the extension hidden)."""
    compiled = path_error._compiled
    path_error._compiled = None
    try:
        return function(*args, **kwargs)
    finally:
        path_error._compiled = compiled


def brute_force(points, polyline):
    """Return the distance of each point to its nearest segment of an open polyline (N x M)."""
    start, delta = polyline[:-1], np.diff(polyline, axis=0)
    relative = points[:, None, :] - start[None]
    t = np.clip(np.sum(relative * delta, axis=2) / np.sum(delta * delta, axis=1), 0.0, 1.0)
    gap = relative - t[..., None] * delta
    return np.sqrt(np.sum(gap * gap, axis=2)).min(axis=1)


def random_walk(rng, count, dimension, long_jumps=0):
    """Return a random polyline; ``long_jumps`` segments 100 times the others."""
    steps = rng.normal(size=(count, dimension)) * rng.uniform(0.01, 1.0, (count, 1))
    steps[rng.choice(count, long_jumps, replace=False)] *= 100.0
    return np.cumsum(steps, axis=0)


def query_points(rng, polyline):
    """Points near and far, on the vertices and on the segments' midpoints."""
    centre, size = polyline.mean(axis=0), np.ptp(polyline, axis=0).max()
    return np.vstack([centre + rng.normal(scale=size, size=(150, polyline.shape[1])),
                      centre + 50.0 * size * rng.normal(size=(10, polyline.shape[1])),
                      polyline + rng.normal(scale=1e-3 * size, size=polyline.shape),
                      polyline, 0.5 * (polyline[1:] + polyline[:-1])])


@needs_compiled
@pytest.mark.parametrize('seed', range(12))
@pytest.mark.parametrize('closed', [False, True])
def test_2d_the_grid_gives_the_k_d_trees_signed_distances_bit_for_bit(seed, closed):
    rng = np.random.default_rng(seed)
    polyline = random_walk(rng, int(rng.integers(2, 400)) + 3 * closed, 2,
                           long_jumps=seed % 3)
    points = query_points(rng, polyline)
    compiled = signed_path_distance(points, polyline, closed=closed)
    assert_array_equal(compiled, kd_tree(signed_path_distance, points, polyline,
                                         closed=closed))
    if not closed:  # another formula (no foot formed): equal to rounding of the path's size
        assert_allclose(np.abs(compiled), brute_force(points, polyline), rtol=1e-12,
                        atol=1e-14 * np.abs(polyline).max())


@needs_compiled
@pytest.mark.parametrize('seed', range(12))
def test_3d_the_grid_gives_the_k_d_trees_distances(seed):
    rng = np.random.default_rng(100 + seed)
    polyline = random_walk(rng, int(rng.integers(2, 400)), 3, long_jumps=seed % 3)
    points = query_points(rng, polyline)
    compiled = path_distance(points, polyline)
    scale = np.abs(polyline).max()
    assert_allclose(compiled, kd_tree(path_distance, points, polyline), rtol=1e-15,
                    atol=1e-15 * scale)
    assert_allclose(compiled, brute_force(points, polyline), rtol=1e-12, atol=1e-14 * scale)


@needs_compiled
def test_a_dense_circle_as_the_flywheel_study_has_it():
    # 4,000 segments, the points 0.1 mm off: the study's case, the grid's common one.
    angle = np.linspace(0.0, 2.0 * np.pi, 4001)
    circle = 0.1 * np.column_stack([np.cos(angle), np.sin(angle)])
    rng = np.random.default_rng(7)
    points = np.vstack([circle[:-1] + rng.normal(scale=1e-4, size=(4000, 2)), [[0.0, 0.0]]])
    compiled = signed_path_distance(points, circle)
    assert_array_equal(compiled, kd_tree(signed_path_distance, points, circle))
    assert_allclose(compiled[-1], 0.1, rtol=1e-4)  # the centre: left of counter-clockwise


@needs_compiled
@pytest.mark.parametrize('axis', [0, 1])
def test_a_path_with_no_extent_in_one_axis(axis):
    # A straight motion of one joint: the grid is one cell wide across it.
    line = np.zeros((50, 2))
    line[:, axis] = np.linspace(-1.0, 1.0, 50) ** 3
    rng = np.random.default_rng(axis)
    points = rng.uniform(-2.0, 2.0, size=(300, 2))
    compiled = signed_path_distance(points, line)
    assert_array_equal(compiled, kd_tree(signed_path_distance, points, line))
    assert_allclose(np.abs(compiled), brute_force(points, line), rtol=1e-12, atol=1e-14)


@needs_compiled
def test_one_segment_and_a_point_on_its_end():
    segment = np.array([[0.0, 0.0], [2.0, 0.0]])
    points = np.array([[1.0, 1.0], [1.0, -1.0], [3.0, -0.5], [2.0, 0.0], [-1.0, 0.5]])
    hypot = np.hypot(1.0, 0.5)
    assert_allclose(signed_path_distance(points, segment), [1.0, -1.0, -hypot, 0.0, hypot],
                    rtol=1e-15)
    assert_array_equal(path_distance(np.c_[points, np.zeros(5)], np.c_[segment, [0.0, 0.0]]),
                       np.abs(signed_path_distance(points, segment)))


@needs_compiled
def test_the_search_refuses_arrays_of_the_wrong_shape():
    search = path_error._compiled.nearest_segments
    start, delta, length_sq = np.zeros((3, 2)), np.ones((3, 2)), np.full(3, 2.0)
    out = np.empty(4, dtype=np.int64), np.empty(4), np.empty(4)
    with pytest.raises(ValueError, match='end'):
        search(np.zeros((4, 2)), start, delta, length_sq, None, *out)
    with pytest.raises(ValueError, match='D = 2 or 3'):
        search(np.zeros((4, 4)), np.zeros((3, 4)), np.ones((3, 4)), length_sq, None, *out)
    with pytest.raises(ValueError, match='segment must be a C-contiguous 1-D int64'):
        search(np.zeros((4, 2)), start, delta, length_sq, start + delta, np.empty(4),
               out[1], out[2])
    with pytest.raises(ValueError, match='points must be a C-contiguous 2-D float64'):
        search(np.zeros((4, 2), dtype=np.float32), start, delta, length_sq, start + delta,
               *out)
    with pytest.raises(TypeError, match='8 arguments'):
        search(np.zeros((4, 2)))


def test_the_path_error_needs_no_scipy_spatial_where_compiled():
    import subprocess
    import sys
    if path_error.BACKEND != 'compiled':
        pytest.skip('the path-error extension is not built: the k-d tree search runs')
    code = ('import sys\nimport numpy as np\n'
            'from flexarm_control.evaluation.path_error import signed_path_distance\n'
            'signed_path_distance(np.zeros((3, 2)), [[0.0, 1.0], [1.0, 1.0], [2.0, 0.0]])\n'
            'print("scipy.spatial" in sys.modules)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == 'False'
