"""
The reference that trajectory goals command, as joint_trajectory_controller executes them.

A goal starts at its header stamp, or on receipt when the stamp is zero; it replaces the
rest of the previous goal from then on and is followed from the state at that moment to
its first point, then from point to point; goals that cannot run are rejected (the module
description of :mod:`.alignment` says it in full). :func:`goal_reference` gives the
reference at the measurement times, :func:`goal_value` one goal at any times (the
streaming metrics use it too).
"""

import numpy as np

from flexarm_control.evaluation.clocks import map_to_stamp_clock

__all__ = ['GOAL_STARTS', 'goal_reference', 'goal_value']

#: Where a new goal is followed from: the measured position or the previous reference.
GOAL_STARTS = ('measured', 'reference')


class _MeasuredState:
    """The measured values a goal starts from: per joint, the latest finite one."""

    def __init__(self, times, values):
        self.times, self.values = times, values
        self.finite = [np.flatnonzero(np.isfinite(values[:, j])) for j in range(values.shape[1])]

    def at(self, at):
        """Return the latest finite value at or before ``at`` (else the first) per joint."""
        out = np.full(self.values.shape[1], np.nan)
        row = int(np.searchsorted(self.times, at, side='right')) - 1
        for j, finite in enumerate(self.finite):
            if finite.size:
                k = int(np.searchsorted(finite, row, side='right')) - 1
                out[j] = self.values[finite[k] if k >= 0 else finite[0], j]
        return out


def goal_reference(reference, columns, clock, measured, times, measured_values, interp,
                   goal_from='measured'):
    """
    Compute the reference that trajectory goals command, at the measurement times.

    Parameters
    ----------
    reference : JointSeries
        A trajectory series (``kind == 'trajectory'``).
    columns : sequence of int
        The reference columns of the evaluated joints.
    clock : {'stamp', 'receive'}
        The clock of ``times``.
    measured : JointSeries
        Maps receipt onto the stamp clock.
    times : numpy.ndarray of int64, shape (K,)
        Measurement times on ``clock``, ascending.
    measured_values : numpy.ndarray, shape (K, nj)
        The measured positions at ``times`` (the state a goal starts from).
    interp : {'hold', 'linear'}
        Between a goal's points: linear, or the latest point held.
    goal_from : {'measured', 'reference'}
        What a new goal is followed from (see the module description).

    Returns
    -------
    values : numpy.ndarray, shape (K, nj)
        NaN before the first goal starts.
    info : dict
        ``goals``, ``accepted``, ``rejected``, ``superseded`` (replaced before their last
        point), ``start`` (how goals start: ``stamp``, ``receipt`` or both), ``goal_from``,
        ``first_ns``, ``end_ns`` (first start, last point time of the last goal).

    """
    if goal_from not in GOAL_STARTS:
        raise ValueError(f'goal_from must be one of {", ".join(GOAL_STARTS)}, got {goal_from!r}')
    goals = reference.goals
    count = len(goals)
    receipt = goals.receive_ns
    stamps = goals.stamp_ns if goals.stamp_ns is not None else np.zeros(count, dtype=np.int64)
    on_receipt = stamps == 0
    mapped = map_to_stamp_clock(receipt, measured)
    if clock == 'stamp':
        received = mapped
        start = np.where(on_receipt, mapped, stamps)
    else:
        received = receipt
        # A stamped goal keeps its delay after receipt, measured on the stamp clock.
        usable = measured is not None and measured.stamp_ns is not None and np.any(
            measured.stamp_ns)
        delay = np.maximum(stamps - mapped, 0) if usable else np.zeros(count, dtype=np.int64)
        start = np.where(on_receipt, receipt, receipt + delay)
    activation = np.maximum(start, received)
    offsets = reference.offset_ns
    values = reference.position[:, list(columns)]
    rejected, reasons = 0, {}
    timeline = []          # [(activation, goal)], activations ascending
    ever_active = set()
    for g in range(count):
        first, n = int(goals.first_point[g]), int(goals.point_count[g])
        reason = None
        if n == 0:
            reason = 'no points'
        elif n > 1 and np.any(np.diff(offsets[first:first + n]) <= 0):
            reason = 'time_from_start not strictly increasing'
        elif not on_receipt[g] and start[g] + offsets[first + n - 1] < received[g]:
            reason = 'ended before it was received'
        if reason:
            rejected += 1
            reasons[reason] = reasons.get(reason, 0) + 1
            continue
        while timeline and timeline[-1][0] >= activation[g]:
            timeline.pop()
        timeline.append((int(activation[g]), g))
        ever_active.add(g)
    out = np.full((times.size, len(columns)), np.nan)
    superseded = 0
    kept = {g for _, g in timeline}
    superseded += len(ever_active - kept)  # replaced before they started
    previous = None
    measured_state = _MeasuredState(times, measured_values)
    for index, (a, g) in enumerate(timeline):
        end = timeline[index + 1][0] if index + 1 < len(timeline) else None
        first, n = int(goals.first_point[g]), int(goals.point_count[g])
        point_times = start[g] + offsets[first:first + n]
        if end is not None and end < point_times[-1]:
            superseded += 1
        if goal_from == 'reference' and previous is not None:
            state = goal_value(previous, a, interp)
        else:
            state = measured_state.at(a)
        points = values[first:first + n].copy()
        missing = np.isnan(points)
        if np.any(missing):  # joints a goal leaves out hold where they are
            points = np.where(missing, state[None, :], points)
        goal = (a, point_times, points, state)
        lo = int(np.searchsorted(times, a, side='left'))
        hi = times.size if end is None else int(np.searchsorted(times, end, side='left'))
        if hi > lo:
            out[lo:hi] = goal_value(goal, times[lo:hi], interp)
        previous = goal
    starts = 'receipt' if np.all(on_receipt) else 'stamp' if not np.any(on_receipt) else \
        'stamp or receipt'
    if clock == 'receive' and not np.all(on_receipt):
        starts += ' (stamped delays kept on the receive clock)'
    info = {'goals': count, 'accepted': count - rejected, 'rejected': rejected,
            'rejected_reasons': reasons, 'superseded': superseded, 'start': starts,
            'goal_from': goal_from,
            'first_ns': int(timeline[0][0]) if timeline else None,
            'end_ns': (int(start[timeline[-1][1]] + offsets[
                int(goals.first_point[timeline[-1][1]])
                + int(goals.point_count[timeline[-1][1]]) - 1]) if timeline else None)}
    return out, info


def goal_value(goal, at, interp):
    """Evaluate one goal (activation, point times, points, start state) at times ``at``."""
    activation, point_times, points, state = goal
    scalar = np.ndim(at) == 0
    at = np.atleast_1d(np.asarray(at, dtype=np.int64))
    # Relative ns as floats: epoch ns in float64 would lose 256 ns of resolution.
    knots = point_times - activation
    rows = points
    if activation < point_times[0]:  # the way from the state at activation to point 0
        knots = np.concatenate([[0], knots])
        rows = np.vstack([state[None, :], points])
    knots = knots.astype(np.float64)
    elapsed = (at - activation).astype(np.float64)
    out = np.empty((at.size, rows.shape[1]))
    if interp == 'linear':
        for j in range(rows.shape[1]):
            out[:, j] = np.interp(elapsed, knots, rows[:, j])
    else:
        index = np.searchsorted(knots, elapsed, side='right') - 1
        out[:] = rows[np.maximum(index, 0)]
    return out[0] if scalar else out
