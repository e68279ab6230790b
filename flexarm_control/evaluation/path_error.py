"""
Signed distance from points to a reference path (a 2-D polyline).

The path error of the end effector is the signed minimum distance from the
actual point to the reference *path* (not to the time-indexed set-point), so
a pure timing lag along the path costs nothing. Positive means the point lies
to the left of the direction of travel. For a path in space (3-D points,
:func:`path_distance`) the distance has no side.

The search for each point's nearest segment runs in C where ``setup.py`` built
``_nearest_segment.c`` (a uniform grid over the segments, searched ring by ring, exact);
otherwise here, on a k-d tree of the vertices (scipy.spatial, 0.5 s to import), certified
exact the same way. A distance is the same operations in the same order in both, so they
agree (``test/test_path_error.py``); only on an exact tie between two segments may the two
pick different ones.
"""

import itertools

import numpy as np

try:
    from flexarm_control.evaluation import _nearest_segment as _compiled
except ImportError:  # no C compiler at build time: the k-d tree search below
    _compiled = None

__all__ = ['BACKEND', 'signed_path_distance', 'path_distance', 'clean_polyline',
           'is_closed_polyline']

#: ``'compiled'`` (the C grid search) or ``'kdtree'`` (scipy.spatial, imported on use).
BACKEND = 'kdtree' if _compiled is None else 'compiled'

#: Relative gap (w.r.t. the bounding-box diagonal) under which the first and
#: last vertex are considered the same point, i.e. the path is closed.
CLOSED_RELATIVE_TOLERANCE = 1e-6

#: Number of nearest vertices queried per point before the exactness check.
NEAREST_VERTICES = 8


def clean_polyline(polyline, dimension=2) -> np.ndarray:
    """
    Validate a polyline and drop consecutive duplicate vertices.

    Parameters
    ----------
    polyline : array_like, shape (M, dimension)
        Vertices in travel order.
    dimension : int, optional
        2 (default, a planar path) or 3.

    Returns
    -------
    numpy.ndarray, shape (K, dimension)
        Vertices with zero-length segments removed (e.g. a trajectory holding
        still at its end), ``K <= M``.

    Raises
    ------
    ValueError
        If the shape is wrong, values are non-finite, or fewer than two
        distinct vertices remain.

    """
    vertices = np.asarray(polyline, dtype=float)
    if vertices.ndim != 2 or vertices.shape[1] != dimension:
        raise ValueError(f'polyline must have shape (M, {dimension}), got {vertices.shape}')
    if not np.all(np.isfinite(vertices)):
        raise ValueError('polyline contains non-finite values')
    if vertices.shape[0] == 0:
        raise ValueError('polyline is empty')
    keep = np.ones(vertices.shape[0], dtype=bool)
    keep[1:] = np.any(np.diff(vertices, axis=0) != 0.0, axis=1)
    vertices = vertices[keep]
    if vertices.shape[0] < 2:
        raise ValueError('polyline needs at least two distinct vertices')
    return vertices


def is_closed_polyline(vertices: np.ndarray,
                       relative_tolerance: float = CLOSED_RELATIVE_TOLERANCE) -> bool:
    """
    Tell whether the first and last vertex coincide (closed path).

    Parameters
    ----------
    vertices : numpy.ndarray, shape (M, 2)
        Polyline vertices.
    relative_tolerance : float, optional
        Allowed gap relative to the bounding-box diagonal.

    Returns
    -------
    bool
        True if ``|v[0] - v[-1]| <= relative_tolerance * diagonal`` and the
        path has at least three other vertices.

    """
    if vertices.shape[0] < 4:
        return False
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    gap = float(np.linalg.norm(vertices[0] - vertices[-1]))
    return gap <= relative_tolerance * diagonal


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


class _Polyline:
    """Segments, tangents and vertex pseudo-tangents of a cleaned polyline."""

    def __init__(self, vertices: np.ndarray, closed: bool):
        self.vertices = vertices
        self.closed = closed
        count = vertices.shape[0]
        self.segment_count = count if closed else count - 1
        starts = np.arange(self.segment_count)
        self.segment_start = starts
        self.segment_end = (starts + 1) % count
        # Each segment's end vertices, (S, 2): the compiled search takes them as they are.
        self.start = vertices[self.segment_start]
        self.end = vertices[self.segment_end]
        self.delta = self.end - self.start
        self.length_sq = np.einsum('ij,ij->i', self.delta, self.delta)
        lengths = np.sqrt(self.length_sq)
        self.max_length = float(lengths.max())
        unit_tangent = self.delta / lengths[:, None]
        # At a vertex the foot is shared by two segments; the sum of their
        # unit tangents (bisector direction) gives the correct side for any
        # point whose nearest path point is that vertex.
        vertex_tangent = np.zeros_like(vertices)
        vertex_tangent[self.segment_start] += unit_tangent
        vertex_tangent[self.segment_end] += unit_tangent
        norms = np.linalg.norm(vertex_tangent, axis=1)
        hairpin = norms < 1e-12
        if np.any(hairpin):
            # A 180-degree reversal has no meaningful side; use the outgoing
            # (or, at the very end, incoming) segment.
            outgoing = np.minimum(np.arange(count), self.segment_count - 1)
            vertex_tangent[hairpin] = unit_tangent[outgoing[hairpin]]
            norms[hairpin] = 1.0
        self.vertex_tangent = vertex_tangent / norms[:, None]
        self.unit_tangent = unit_tangent
        # Contiguous per-segment columns for the gathers of distance_to_segments.
        self.start_x = self.start[:, 0].copy()
        self.start_y = self.start[:, 1].copy()
        self.end_x = self.end[:, 0].copy()
        self.end_y = self.end[:, 1].copy()
        self.delta_x = self.delta[:, 0].copy()
        self.delta_y = self.delta[:, 1].copy()

    def segments_at_vertices(self, vertex_index: np.ndarray) -> tuple:
        """Return the two segment indices adjacent to each vertex and validity."""
        before = vertex_index - 1
        after = vertex_index.copy()
        if self.closed:
            before %= self.segment_count
            return before, np.ones_like(before, bool), after, np.ones_like(after, bool)
        return (before, before >= 0, np.minimum(after, self.segment_count - 1),
                after < self.segment_count)

    def distance_to_segments(self, px, py, segment):
        """
        Unsigned distance and clamped parameter for point/segment pairs.

        ``px``, ``py`` broadcast against ``segment`` (e.g. shape (N, 1) against (N, k)).
        The feet are not formed here (only the chosen pairs need them: :meth:`foot`).
        """
        # Per coordinate, on contiguous per-segment columns, in place: numpy's cost per
        # temporary dominates these element counts. Each value is the same operations in
        # the same order as parameter = ((p - s) . d) / |d|^2, clipped, foot = s + t d.
        sx, sy = self.start_x[segment], self.start_y[segment]
        dx, dy = self.delta_x[segment], self.delta_y[segment]
        parameter = px - sx
        parameter *= dx
        other = py - sy
        other *= dy
        parameter += other
        parameter /= self.length_sq[segment]
        np.clip(parameter, 0.0, 1.0, out=parameter)
        ex, ey = self._feet_into(segment, parameter, sx, sy, dx, dy)
        np.subtract(px, ex, out=ex)
        np.subtract(py, ey, out=ey)
        ex *= ex
        ey *= ey
        ex += ey
        return np.sqrt(ex, out=ex), parameter

    def _feet_into(self, segment, parameter, sx, sy, dx, dy):
        """Return the feet s + t d as (x, y), written over ``dx`` and ``dy``."""
        fx = np.multiply(parameter, dx, out=dx)
        fx += sx
        fy = np.multiply(parameter, dy, out=dy)
        fy += sy
        # The exact vertex where clamped to the end, so both adjacent segments agree.
        at_end = parameter == 1.0
        if at_end.any():
            fx[at_end] = self.end_x[segment[at_end]]
            fy[at_end] = self.end_y[segment[at_end]]
        return fx, fy

    def foot(self, segment, parameter):
        """Return the foot on each segment at its clamped parameter, shape (N, 2)."""
        return np.stack(self._feet_into(
            segment, parameter, self.start_x[segment], self.start_y[segment],
            self.delta_x[segment], self.delta_y[segment]), axis=-1)

    def signed(self, points, segment, parameter, distance) -> np.ndarray:
        """Apply the left-positive sign convention to the chosen feet."""
        foot = self.foot(segment, parameter)
        tangent = self.unit_tangent[segment]
        at_start = parameter <= 0.0
        at_end = parameter >= 1.0
        tangent = np.where(at_start[:, None],
                           self.vertex_tangent[self.segment_start[segment]], tangent)
        tangent = np.where(at_end[:, None],
                           self.vertex_tangent[self.segment_end[segment]], tangent)
        side = np.sign(_cross(tangent, points - foot))
        return side * distance


def _compiled_search(query, start, delta, length_sq, end):
    """Return the C search's nearest segment, parameter and distance of every point."""
    n = query.shape[0]
    segment = np.empty(n, dtype=np.int64)
    parameter = np.empty(n)
    distance = np.empty(n)
    _compiled.nearest_segments(np.ascontiguousarray(query), np.ascontiguousarray(start),
                               np.ascontiguousarray(delta), np.ascontiguousarray(length_sq),
                               None if end is None else np.ascontiguousarray(end),
                               segment, parameter, distance)
    return segment, parameter, distance


def _nearest_vertices(vertices, query):
    """Return the k-d tree, k and each query point's k nearest vertices (distances, ids)."""
    from scipy.spatial import cKDTree  # 2 s to import: only where a path is scored
    tree = cKDTree(vertices)
    k = min(NEAREST_VERTICES, vertices.shape[0])
    distance, index = tree.query(query, k=k)
    return tree, k, distance.reshape(query.shape[0], k), index.reshape(query.shape[0], k)


def signed_path_distance(points, polyline, closed=None) -> np.ndarray:
    """
    Signed minimum distance from points to a polyline.

    Where the extension is built, each point's nearest segment is searched on a
    grid over the segments (exact; see the module docstring). Otherwise a k-d tree
    on the vertices is used: for every point the ``k = 8`` nearest
    vertices are found and the segments adjacent to them are evaluated. The
    result is then certified exact: any segment not evaluated has both end
    vertices at least ``r_k`` away (``r_k`` = distance to the k-th nearest
    vertex) and thus lies at least ``r_k - L_max / 2`` away. Points where
    that bound does not beat the candidate distance are re-done with a
    radius query covering every vertex that could belong to a closer segment.
    Memory and time are about O((N + M) log M); no N x M matrix is built.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Query points (e.g. actual end-effector positions).
    polyline : array_like, shape (M, 2)
        Path vertices in the direction of travel. Consecutive duplicates are
        dropped.
    closed : bool or None, optional
        Treat the polyline as a closed loop. ``None`` (default) detects it:
        closed when the first and last vertex coincide within 1e-6 of the
        bounding-box diagonal, in which case the last vertex is merged into
        the first.

    Returns
    -------
    numpy.ndarray, shape (N,)
        Distance to the nearest point on the polyline, positive when the
        point is to the left of the direction of travel, i.e. the sign of the
        z-component of ``tangent x (point - foot)``. When the foot is a
        vertex the bisector of the two adjacent segment tangents is used.

    """
    query = np.asarray(points, dtype=float)
    if query.ndim != 2 or query.shape[1] != 2:
        raise ValueError(f'points must have shape (N, 2), got {query.shape}')
    if not np.all(np.isfinite(query)):
        raise ValueError('points contain non-finite values')
    vertices = clean_polyline(polyline)
    if closed is None:
        closed = is_closed_polyline(vertices)
        if closed:
            vertices = vertices[:-1]
    elif closed and np.array_equal(vertices[0], vertices[-1]):
        vertices = vertices[:-1]
    if closed and vertices.shape[0] < 3:
        raise ValueError('a closed polyline needs at least three distinct vertices')
    path = _Polyline(vertices, bool(closed))
    if query.shape[0] == 0:
        return np.zeros(0)
    if _compiled is not None:
        segment, parameter, distance = _compiled_search(query, path.start, path.delta,
                                                        path.length_sq, path.end)
        return path.signed(query, segment, parameter, distance)

    tree, k, vertex_distance, vertex_index = _nearest_vertices(vertices, query)

    before, before_ok, after, after_ok = path.segments_at_vertices(vertex_index)
    candidates = np.concatenate([before, after], axis=1)
    valid = np.concatenate([before_ok, after_ok], axis=1)
    qx = np.ascontiguousarray(query[:, 0])
    qy = np.ascontiguousarray(query[:, 1])
    distance, parameter = path.distance_to_segments(qx[:, None], qy[:, None], candidates)
    distance[~valid] = np.inf
    best = np.argmin(distance, axis=1)
    rows = np.arange(query.shape[0])
    best_segment = candidates[rows, best]
    best_distance = distance[rows, best]
    best_parameter = parameter[rows, best]

    # Exactness certificate (see docstring); exhaustive when k covers all.
    if k < vertices.shape[0]:
        uncertain = best_distance > vertex_distance[:, -1] - 0.5 * path.max_length
        if np.any(uncertain):
            _refine(tree, path, qx, qy, np.flatnonzero(uncertain), best_segment,
                    best_distance, best_parameter)
    return path.signed(query, best_segment, best_parameter, best_distance)


def _refine(tree, path, qx, qy, point_ids, best_segment, best_distance,
            best_parameter) -> None:
    """Exact search for uncertain points via a radius query (in place)."""
    # A segment closer than d has a point within d, hence an end vertex
    # within d + L/2 of the query point.
    scale = max(1.0, float(np.abs(path.vertices).max()))
    radius = best_distance[point_ids] + 0.5 * path.max_length + 1e-9 * scale
    neighbour_lists = tree.query_ball_point(np.column_stack([qx[point_ids], qy[point_ids]]),
                                            r=radius)
    counts = np.fromiter(map(len, neighbour_lists), dtype=int, count=len(point_ids))
    if counts.sum() == 0:
        return
    owner = np.repeat(point_ids, counts)
    vertex_index = np.fromiter(itertools.chain.from_iterable(neighbour_lists), dtype=int,
                               count=int(counts.sum()))
    before, before_ok, after, after_ok = path.segments_at_vertices(vertex_index)
    # Both segments adjacent to each vertex as two columns; owner stays sorted
    # (np.repeat of increasing ids), so per-point minima come from reduceat.
    pair_segment = np.column_stack([before, after])
    distance, parameter = path.distance_to_segments(qx[owner][:, None], qy[owner][:, None],
                                                    pair_segment)
    distance[~np.column_stack([before_ok, after_ok])] = np.inf
    column = np.argmin(distance, axis=1)
    pair_rows = np.arange(owner.size)
    distance = distance[pair_rows, column]
    segment = pair_segment[pair_rows, column]
    parameter = parameter[pair_rows, column]
    group_start = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    group_min = np.minimum.reduceat(distance, group_start)
    group_size = np.diff(np.r_[group_start, owner.size])
    is_min = distance == np.repeat(group_min, group_size)
    # First index attaining the minimum in each group.
    candidate = np.where(is_min, pair_rows, owner.size)
    chosen = np.minimum.reduceat(candidate, group_start)
    ids = owner[group_start]
    better = distance[chosen] < best_distance[ids]
    ids = ids[better]
    chosen = chosen[better]
    best_segment[ids] = segment[chosen]
    best_distance[ids] = distance[chosen]
    best_parameter[ids] = parameter[chosen]


def path_distance(points, polyline):
    """
    Distance from points in space to a 3-D polyline (open, in travel order).

    The compiled grid search where it is built (as :func:`signed_path_distance`);
    otherwise every point is compared with the segments next to its nearest vertices (k-d
    tree) and then certified exact by a radius query where that bound does not settle it.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Query points, m.
    polyline : array_like, shape (M, 3)
        Path vertices; consecutive duplicates are dropped.

    Returns
    -------
    numpy.ndarray, shape (N,)
        Distance to the nearest point on the polyline (no sign).

    """
    query = np.asarray(points, dtype=float)
    if query.ndim != 2 or query.shape[1] != 3:
        raise ValueError(f'points must have shape (N, 3), got {query.shape}')
    if not np.all(np.isfinite(query)):
        raise ValueError('points contain non-finite values')
    vertices = clean_polyline(polyline, dimension=3)
    path = _Segments(vertices)
    if query.shape[0] == 0:
        return np.zeros(0)
    if _compiled is not None:
        return _compiled_search(query, path.start, path.delta, path.length_sq, None)[2]
    tree, k, vertex_distance, vertex_index = _nearest_vertices(vertices, query)
    best = path.nearest(query, vertex_index)
    if k < vertices.shape[0]:
        uncertain = np.flatnonzero(best > vertex_distance[:, -1] - 0.5 * path.max_length)
        scale = max(1.0, float(np.abs(vertices).max()))
        for i in uncertain:
            radius = best[i] + 0.5 * path.max_length + 1e-9 * scale
            near = np.asarray(tree.query_ball_point(query[i], r=radius), dtype=int)
            if near.size:
                best[i] = min(best[i], float(path.nearest(query[i:i + 1], near[None, :])[0]))
    return best


class _Segments:
    """Segments of an open polyline in any dimension (for :func:`path_distance`)."""

    def __init__(self, vertices):
        self.vertices = vertices
        self.start = vertices[:-1]
        self.delta = vertices[1:] - vertices[:-1]
        self.length_sq = np.einsum('ij,ij->i', self.delta, self.delta)
        self.max_length = float(np.sqrt(self.length_sq.max()))
        self.count = self.delta.shape[0]

    def nearest(self, points, vertex_index):
        """Smallest distance from each point to the segments next to its given vertices."""
        segments = np.concatenate([np.maximum(vertex_index - 1, 0),
                                   np.minimum(vertex_index, self.count - 1)], axis=1)
        relative = points[:, None, :] - self.start[segments]
        delta = self.delta[segments]
        parameter = np.clip(np.einsum('...j,...j->...', relative, delta)
                            / self.length_sq[segments], 0.0, 1.0)
        gap = relative - parameter[..., None] * delta
        return np.sqrt(np.einsum('...j,...j->...', gap, gap)).min(axis=1)
