"""
Streaming evaluation: the offline metrics, one message at a time, in bounded memory.

:class:`StreamingEvaluator` takes reference goals (``JointTrajectory``) or set-points and
measurements as they arrive, puts the reference at each measurement's stamp exactly as
the offline alignment (:mod:`.alignment`) does, and keeps per joint running statistics of
``e = reference - measured``: max |e|, the sums for RMS, and Welford's mean and variance of
``e`` and ``|e|`` (mean, std, e.i. = mean|e| + 3 std|e|, population std). What it holds
does not grow with the run: the running sums, the goals in force, a few reference samples,
measurements waiting for the reference sample after them (set-points; bounded), and a
decimated copy of the series for the plots (at most ``plot_points`` samples).

Where every message arrived, the final max, RMS and e.i. equal the offline evaluation of
the same messages to rounding (~1e-15 relative; the offline sums are numpy's pairwise
sums, these are running ones). The chattering index differs by design: offline it is the
mean |high-pass| of a zero-phase (forward-backward, ``sosfiltfilt``) Butterworth, which
needs the whole signal; live it is the same Butterworth run forward once (``sosfilt``,
causal, zero initial state): the magnitude response is the square root of the offline
one (order 2 instead of an effective 4) and the first ~1/cutoff seconds carry the
filter's start-up transient, so the live index is somewhat higher than the offline one on
the same signal (measured in the tests; stated in ``docs/evaluator.md``). The path error
(``--kinematics``) needs the whole reference path and is offline only.
"""

import math

import numpy as np

from flexarm_control.evaluation.alignment import _goal_value, INTERPOLATIONS, resample
from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.metrics import EvaluationResult, seconds_since
# The running statistics live apart; their names stay importable from here.
from flexarm_control.evaluation.running_statistics import (  # noqa: F401
    _Decimated, CausalChattering, RunningStats, StampGaps)

__all__ = ['RunningStats', 'CausalChattering', 'StampGaps', 'StreamingEvaluator']


def _picked(row, columns):
    """Return ``row``'s values at ``columns`` as floats (NaN where absent: -1 or too short)."""
    width = len(row)
    return np.array([row[c] if 0 <= c < width else np.nan for c in columns], dtype=float)


class StreamingEvaluator:
    """
    The offline evaluation of one reference and one measurement, fed message by message.

    Parameters
    ----------
    joints : sequence of str, optional
        Joints to evaluate (default: every joint both carry, in the measured order).
    interp : {'hold', 'linear'}, optional
        Default: linear for trajectory goals, hold for set-points (as offline).
    goal_from : {'measured', 'reference'}
        What a new goal is followed from.
    cutoff_hz : float
        Chattering high-pass cut-off.
    unit, effort_unit : str
    plot_points : int
        Samples kept for the plots (decimated).
    max_waiting : int
        Set-point references: measurements held until the reference sample after them
        arrives; beyond this many the oldest is scored with what is known (counted).

    Attributes
    ----------
    measurements, goals, setpoints : int
        Messages taken.
    left_out : int
        Measurements before the first reference (as offline).

    """

    def __init__(self, joints=None, interp=None, goal_from='measured', cutoff_hz=20.0,
                 unit='rad', effort_unit='N·m', plot_points=20000, max_waiting=100000):
        if interp is not None and interp not in INTERPOLATIONS:
            raise ValueError(f'interp must be one of {", ".join(INTERPOLATIONS)}')
        self.requested = tuple(joints) if joints else None
        self.interp = interp
        self.goal_from = goal_from
        self.cutoff_hz = float(cutoff_hz)
        self.unit, self.effort_unit = unit, effort_unit
        self.max_waiting = int(max_waiting)
        self.names = None
        self.kind = None          # 'trajectory' or 'setpoint'
        self.stats = None
        self.chattering = None
        self.measurements = self.goals = self.setpoints = 0
        self.left_out = 0
        self.forced = 0
        self.rejected_goals = 0
        self.first_ns = None
        self._plot = _Decimated(plot_points)
        self._effort_plot = _Decimated(plot_points)
        # trajectory goals
        self._unreceived = []     # goals whose receipt waits for the next measurement
        self._timeline = []       # [(activation, goal tuple or None, raw)], ascending
        self._previous = None
        self._last_finite = None
        self._first_finite = None
        # set-points
        self._ref_times, self._ref_values = [], []
        self._waiting = []

    # -- joints -------------------------------------------------------------------------
    def _match(self, measured_names, reference_names):
        if self.names is not None:
            return
        meas, ref = tuple(measured_names), tuple(reference_names)
        if self.requested:
            for joint in self.requested:
                for label, names in (('measured', meas), ('reference', ref)):
                    if names and joint not in names:
                        raise BagError(f'joint {joint!r} is not in the {label} topic (it '
                                       f'names {", ".join(names)})')
            names = self.requested
        else:
            names = tuple(n for n in meas if n in ref)
            if not names:
                raise BagError(f'reference and measurement have no joint name in common '
                               f'({", ".join(ref)} vs {", ".join(meas)})')
        self.names = names
        self._columns_of = {}  # measured names -> columns (:meth:`_columns`)
        self._ref_columns = [ref.index(n) for n in names]
        self.stats = [RunningStats() for _ in names]
        self.chattering = [CausalChattering(self.cutoff_hz) for _ in names]

    def _columns(self, measured_names):
        """
        Return the column of each scored joint in a measurement naming these (-1: absent).

        A publisher may order its joints differently from message to message, or leave one
        out: each message is read by its own names, as the offline merge reads a bag (a
        joint a message does not name is NaN at that sample, not another joint's value).
        """
        key = tuple(measured_names)
        columns = self._columns_of.get(key)
        if columns is None:
            if len(self._columns_of) > 64:  # a stream has few layouts; stay bounded
                self._columns_of = {}
            columns = [key.index(n) if n in key else -1 for n in self.names]
            self._columns_of[key] = columns
        return columns

    # -- input --------------------------------------------------------------------------
    def add_goal(self, stamp_ns, joint_names, points):
        """
        Take a ``JointTrajectory`` goal (received now).

        ``points``: ``(time_from_start ns, positions, velocities, effort, accelerations)``
        per point, as :class:`~.joint_series.Goals` holds them.
        """
        if self.kind == 'setpoint':
            raise BagError('the reference topic carries both trajectories and set-points')
        if self.kind is None:  # measurements before the first goal: before its receipt
            self.left_out += len(self._waiting)
            self._waiting = []
        self.kind = 'trajectory'
        self.goals += 1
        self._unreceived.append((int(stamp_ns), tuple(joint_names), points))

    def add_setpoint(self, time_ns, joint_names, values):
        """Take one set-point reference sample (a JointState or array) at ``time_ns``."""
        if self.kind == 'trajectory':
            raise BagError('the reference topic carries both trajectories and set-points')
        self.kind = 'setpoint'
        self.setpoints += 1
        self._ref_names = tuple(joint_names)
        self._ref_times.append(int(time_ns))
        self._ref_values.append(np.asarray(values, dtype=float))
        self._release()

    def add_measurement(self, time_ns, joint_names, position, effort=None):
        """Take one measurement (positions of ``joint_names``; effort for chattering)."""
        self.measurements += 1
        time_ns = int(time_ns)
        if self.kind == 'trajectory' or (self.kind is None and self._unreceived):
            self._measure_goal(time_ns, joint_names, position, effort)
        else:
            # Set-points, or no reference yet: a set-point stamped before this measurement
            # may still come (another topic), so the measurement waits for one after it.
            self._waiting.append((time_ns, tuple(joint_names), position, effort))
            if self.kind == 'setpoint':
                self._release()
            elif len(self._waiting) > self.max_waiting:
                self._waiting.pop(0)
                self.left_out += 1

    def add_measurements(self, times_ns, joint_names, position, effort=None):
        """
        Take measurements of the same joints at once (as :meth:`add_measurement` each).

        Against trajectory goals a batch in time order is scored in numpy, one goal in
        force at a time (the first measurement of each goal goes the per-message way: it
        starts the goal from the state measured then); the statistics are those of one
        message at a time, to rounding. Set-points, and batches out of time order, are
        taken one message at a time.

        Parameters
        ----------
        times_ns : numpy.ndarray of int64, shape (n,)
            The measurements' times.
        joint_names : sequence of str
            The names of the columns (the same in every measurement of the batch).
        position : numpy.ndarray, shape (n, k)
            The measured values, one row per measurement.
        effort : numpy.ndarray, shape (n, ke), optional
            The measured efforts (chattering), columns as the names.

        """
        times_ns = np.asarray(times_ns, dtype=np.int64)
        n = int(times_ns.size)
        if n == 0:
            return
        goals = self.kind == 'trajectory' or (self.kind is None and self._unreceived)
        if not goals or n < 2 or np.any(times_ns[1:] < times_ns[:-1]):
            for k in range(n):
                self.add_measurement(int(times_ns[k]), joint_names, position[k],
                                     None if effort is None else effort[k])
            return
        self.add_measurement(int(times_ns[0]), joint_names, position[0],
                             None if effort is None else effort[0])
        columns = self._columns(joint_names)
        if min(columns) < 0 or max(columns) >= position.shape[1]:
            for k in range(1, n):
                self.add_measurement(int(times_ns[k]), joint_names, position[k],
                                     None if effort is None else effort[k])
            return
        # The goal in force at each measurement (times ascending: the index only grows);
        # the timeline now starts with the goal in force at the first one, if any.
        activations = np.array([entry[0] for entry in self._timeline], dtype=np.int64)
        index = np.searchsorted(activations, times_ns, side='right') - 1
        values = np.asarray(position, dtype=float)[:, columns]
        efforts = None
        if effort is not None:
            effort = np.asarray(effort, dtype=float)
            efforts = np.full(values.shape, np.nan)
            for j, c in enumerate(columns):
                if c < effort.shape[1]:
                    efforts[:, j] = effort[:, c]
        starts = set((np.flatnonzero(index[1:] != index[:-1]) + 1).tolist())
        bounds = sorted(starts | {1}) + [n]
        self.measurements += n - 1
        for a, b in zip(bounds[:-1], bounds[1:]):
            if a in starts:  # a later goal comes into force: start it as one message would
                self._measure_goal(int(times_ns[a]), joint_names, position[a],
                                   None if effort is None else effort[a])
                a += 1
            if a < b:
                self._measure_run(times_ns[a:b], values[a:b],
                                  None if efforts is None else efforts[a:b], index[a] >= 0)

    def _measure_run(self, t, values, efforts, in_force):
        """Score measurements under the goal in force (``self._timeline[0]``, started)."""
        reference = None
        if in_force:
            reference = _goal_value(self._timeline[0][1], t, self.interp or 'linear')
        finite = np.isfinite(values)
        seen = finite.any(axis=0)
        columns = np.arange(values.shape[1])
        last = values[values.shape[0] - 1 - np.argmax(finite[::-1], axis=0), columns]
        first = values[np.argmax(finite, axis=0), columns]
        self._first_finite = np.where(np.isnan(self._first_finite) & seen, first,
                                      self._first_finite)
        self._last_finite = np.where(seen, last, self._last_finite)
        if reference is None:
            self.left_out += int(t.size)
            return
        self._score_batch(t, values, reference, efforts)

    # -- trajectory goals ---------------------------------------------------------------
    def _measure_goal(self, t, names, position, effort):
        if self.names is None:
            self._match(names, self._unreceived[0][1] if self._unreceived else ())
        columns = self._columns(names)
        values = _picked(position, columns)
        for stamp, goal_names, points in self._unreceived:
            self._accept(stamp, goal_names, points, t)
        self._unreceived = []
        reference = self._reference_at(t, values)
        finite = np.isfinite(values)
        if self._first_finite is None:
            self._first_finite = np.where(finite, values, np.nan)
            self._last_finite = self._first_finite.copy()
        else:
            self._first_finite = np.where(np.isnan(self._first_finite) & finite, values,
                                          self._first_finite)
            self._last_finite = np.where(finite, values, self._last_finite)
        self._score(t, values, reference, effort, columns)

    def _accept(self, stamp, goal_names, points, received):
        columns = [list(goal_names).index(n) if n in goal_names else -1 for n in self.names]
        offsets = np.array([int(p[0]) for p in points], dtype=np.int64)
        reason = None
        if not len(points):
            reason = 'no points'
        elif offsets.size > 1 and np.any(np.diff(offsets) <= 0):
            reason = 'time_from_start not strictly increasing'
        start = received if stamp == 0 else stamp
        if reason is None and stamp != 0 and start + offsets[-1] < received:
            reason = 'ended before it was received'
        if reason:
            self.rejected_goals += 1
            return
        activation = max(start, received)
        rows = np.array([[np.asarray(p[1], dtype=float)[c] if c >= 0 else np.nan
                          for c in columns] for p in points], dtype=float)
        while self._timeline and self._timeline[-1][0] >= activation:
            self._timeline.pop()
        self._timeline.append([activation, None, (start + offsets, rows)])

    def _state_at(self, activation, t, values):
        """Return the measured state a goal starts from (the latest finite at or before)."""
        if activation == t:
            base = self._last_finite if self._last_finite is not None else values
            state = np.where(np.isfinite(values), values, base)
        else:
            state = (self._last_finite.copy() if self._last_finite is not None
                     else values.copy())
        if self._first_finite is not None:
            state = np.where(np.isnan(state), self._first_finite, state)
        return state

    def _reference_at(self, t, values):
        interp = self.interp or 'linear'
        active = None
        for entry in self._timeline:
            if entry[0] > t:
                break
            if entry[1] is None:  # starts now: its state is known now
                activation, (point_times, rows) = entry[0], entry[2]
                if self.goal_from == 'reference' and self._previous is not None:
                    state = _goal_value(self._previous, activation, interp)
                else:
                    state = self._state_at(activation, t, values)
                points = rows.copy()
                missing = np.isnan(points)
                if np.any(missing):
                    points = np.where(missing, state[None, :], points)
                entry[1] = (activation, point_times, points, state)
                if self.first_ns is None:
                    self.first_ns = activation
            active = entry
        if active is None:
            return None
        # Goals before the one in force are over: only the last needs to be kept.
        index = self._timeline.index(active)
        if index:
            del self._timeline[:index]
        self._previous = active[1]
        return _goal_value(active[1], t, interp)

    # -- set-points ---------------------------------------------------------------------
    def _release(self, final=False):
        if self.names is None and self._waiting and self._ref_times:
            self._match(self._waiting[0][1], self._ref_names)
        if self.names is None:
            if final:
                self.left_out += len(self._waiting)
                self._waiting = []
            return
        interp = self.interp or 'hold'
        while self._waiting:
            t = self._waiting[0][0]
            known = self._ref_times and self._ref_times[-1] > t
            if not (known or final or len(self._waiting) > self.max_waiting):
                return
            if not known and not final:
                self.forced += 1
            t, names, position, effort = self._waiting.pop(0)
            columns = self._columns(names)
            values = _picked(position, columns)
            times = np.asarray(self._ref_times, dtype=np.int64)
            refs = np.array([v[self._ref_columns] for v in self._ref_values], dtype=float)
            if times[0] > t:
                self.left_out += 1
                continue
            reference = resample(times, refs, np.array([t], dtype=np.int64), interp)[0]
            if self.first_ns is None:
                self.first_ns = int(times[0])
            self._score(t, values, reference, effort, columns)
            # Keep the reference samples still needed: from the last one at or before t.
            keep = int(np.searchsorted(times, t, side='right')) - 1
            if keep > 0:
                del self._ref_times[:keep], self._ref_values[:keep]

    # -- scoring ------------------------------------------------------------------------
    def _score(self, t, values, reference, effort, columns):
        if reference is None or not np.any(np.isfinite(reference)):
            self.left_out += 1
            return
        error = reference - values
        for j, e in enumerate(error.tolist()):
            if math.isfinite(e):
                self.stats[j].add(e)
        self._plot.add(t, error)
        if effort is not None:
            row = _picked(effort, columns)
            for j, u in enumerate(row.tolist()):
                self.chattering[j].add(t, u)
            self._effort_plot.add(t, row)

    def _score_batch(self, t, values, reference, efforts):
        scored = np.isfinite(reference).any(axis=1)
        if not scored.all():
            self.left_out += int(np.count_nonzero(~scored))
            t, values, reference = t[scored], values[scored], reference[scored]
            efforts = None if efforts is None else efforts[scored]
            if not t.size:
                return
        error = reference - values
        finite = np.isfinite(error)
        for j, stats in enumerate(self.stats):
            column = error[:, j]
            stats.add_batch(column if finite[:, j].all() else column[finite[:, j]])
        self._plot.add_batch(t, error)
        if efforts is not None:
            for j, chattering in enumerate(self.chattering):
                chattering.add_batch(t, efforts[:, j])
            self._effort_plot.add_batch(t, efforts)

    # -- results ------------------------------------------------------------------------
    def finish(self):
        """Score what still waits (set-points) and return the final result."""
        if self.kind == 'setpoint':
            self._release(final=True)
        return self.result()

    def result(self):
        """
        Return the metrics so far as an :class:`~.metrics.EvaluationResult`.

        Raises
        ------
        BagError
            Nothing evaluable arrived yet.

        """
        if self.names is None or not any(s.count for s in self.stats):
            raise BagError(f'nothing to evaluate yet ({self.measurements} measurements, '
                           f'{self.goals + self.setpoints} reference messages)')
        signals = {name: s.stats(self.unit) for name, s in zip(self.names, self.stats)
                   if s.count}
        chattering = {}
        for name, c in zip(self.names, self.chattering):
            value = c.value()
            if value is not None:
                chattering[name] = value
        origin = self.first_ns if self.first_ns is not None else 0
        times, errors = self._plot.arrays(len(self.names))
        effort_times, efforts = self._effort_plot.arrays(len(self.names))
        return EvaluationResult(
            signals=signals, chattering=chattering, chattering_unit=str(self.effort_unit),
            chattering_cutoff_hz=self.cutoff_hz,
            samples=int(max(s.count for s in self.stats)),
            times=seconds_since(times, origin),
            error_series={n: errors[:, j] for j, n in enumerate(self.names) if n in signals},
            effort_times=seconds_since(effort_times, origin),
            effort_series={n: efforts[:, j] for j, n in enumerate(self.names)
                           if n in chattering and efforts.size})
