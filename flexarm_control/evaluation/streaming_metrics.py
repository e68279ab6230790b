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
from flexarm_control.evaluation.metrics import (
    _highpass, ErrorStats, EvaluationResult, seconds_since)
from scipy.signal import sosfilt

__all__ = ['RunningStats', 'CausalChattering', 'StampGaps', 'StreamingEvaluator']


class RunningStats:
    """Running max |e|, sum e**2 and Welford's mean/variance of e and |e|."""

    def __init__(self):
        self.count = 0
        self.max_abs = 0.0
        self.sum_sq = 0.0
        self.mean = 0.0
        self.m2 = 0.0
        self.abs_mean = 0.0
        self.abs_m2 = 0.0

    def add(self, e):
        """Add one error sample (finite)."""
        self.count += 1
        a = abs(e)
        if a > self.max_abs:
            self.max_abs = a
        self.sum_sq += e * e
        n = self.count
        delta = e - self.mean
        self.mean += delta / n
        self.m2 += delta * (e - self.mean)
        delta = a - self.abs_mean
        self.abs_mean += delta / n
        self.abs_m2 += delta * (a - self.abs_mean)

    def add_batch(self, e):
        """
        Add error samples at once (a finite 1-D array).

        The batch's own sums are folded into the running ones (Chan, Golub and LeVeque's
        pairwise update of the mean and the sum of squared deviations): the same
        statistics as one :meth:`add` per sample, to rounding.
        """
        m = int(e.size)
        if m == 0:
            return
        a = np.abs(e)
        self.max_abs = max(self.max_abs, float(a.max()))
        self.sum_sq += float(np.dot(e, e))
        self.mean, self.m2 = self._merge(self.mean, self.m2, e, m)
        self.abs_mean, self.abs_m2 = self._merge(self.abs_mean, self.abs_m2, a, m)
        self.count += m

    def _merge(self, mean, m2, values, m):
        batch_mean = float(values.mean())
        deviation = values - batch_mean
        batch_m2 = float(np.dot(deviation, deviation))
        n = self.count + m
        delta = batch_mean - mean
        return (mean + delta * m / n,
                m2 + batch_m2 + delta * delta * (self.count * m / n))

    def stats(self, unit):
        """Return the :class:`~.metrics.ErrorStats` so far (None before any sample)."""
        n = self.count
        if n == 0:
            return None
        return ErrorStats(max=float(self.max_abs), rms=math.sqrt(self.sum_sq / n),
                          ei=float(self.abs_mean + 3.0 * math.sqrt(max(self.abs_m2 / n, 0.0))),
                          mean=float(self.mean), std=math.sqrt(max(self.m2 / n, 0.0)),
                          unit=str(unit), samples=int(n))


class CausalChattering:
    """
    Mean |high-pass(u)| with a causal Butterworth (``sosfilt`` with its state kept).

    The sample time is the median step of the first ``learn`` samples (the offline index
    uses the median step of all of them); samples before that are kept and filtered once
    the filter exists.
    """

    def __init__(self, cutoff_hz, order=2, learn=64):
        self.cutoff_hz = float(cutoff_hz)
        self.order = int(order)
        self.learn = int(learn)
        self._times, self._values = [], []
        self.sos = None
        self.state = None
        self.sample_time = None
        self.count = 0
        self.sum_abs = 0.0
        self.problem = None

    def add(self, time_ns, value):
        """Add one effort sample (non-finite samples are skipped)."""
        if not math.isfinite(value):
            return
        if self.sos is None:
            self._times.append(int(time_ns))
            self._values.append(float(value))
            if len(self._times) >= self.learn:
                self._start()
                if self.sos is None:  # no filter from these: a window, memory bounded
                    del self._times[:-self.learn], self._values[:-self.learn]
            return
        self._filter((float(value),))

    def add_batch(self, times_ns, values):
        """Add effort samples at once (as :meth:`add` for each; non-finite skipped)."""
        finite = np.isfinite(values)
        if not finite.all():
            times_ns, values = times_ns[finite], values[finite]
        k, n = 0, int(values.size)
        while k < n and self.sos is None:  # the sample time is learnt sample by sample
            self.add(int(times_ns[k]), float(values[k]))
            k += 1
        if k < n:
            # sosfilt runs the same recursion as _filter, in C, from the state kept.
            out, state = sosfilt(self.sos, values[k:], zi=np.asarray(self.state, dtype=float))
            self.state = state.tolist()
            self.count += n - k
            self.sum_abs += float(np.sum(np.abs(out)))

    def _start(self):
        steps = np.diff(np.asarray(self._times, dtype=np.int64)) * 1e-9
        steps = steps[steps > 0]
        if not steps.size:
            self.problem = 'no time step between the effort samples'
            return
        self.sample_time = float(np.median(steps))
        nyquist = 0.5 / self.sample_time
        if not 0 < self.cutoff_hz < nyquist:
            self.problem = (f'cutoff {self.cutoff_hz:g} Hz is not below Nyquist '
                            f'{nyquist:g} Hz')
            return
        self.sos = _highpass(self.order, self.cutoff_hz, 1.0 / self.sample_time).copy()
        # Sections as Python floats: one sample through a scalar biquad costs ~1 us, a
        # sosfilt call per sample ~100 us.
        self._sections = [tuple(float(c) for c in row) for row in self.sos]
        self.state = [[0.0, 0.0] for _ in self._sections]
        values = list(self._values)
        self._times, self._values = [], []
        self._filter(values)

    def _filter(self, values):
        # Transposed direct form II, section after section: the recursion sosfilt runs.
        sections, state = self._sections, self.state
        total = 0.0
        for x in values:
            for (b0, b1, b2, _, a1, a2), z in zip(sections, state):
                y = b0 * x + z[0]
                z[0] = b1 * x - a1 * y + z[1]
                z[1] = b2 * x - a2 * y
                x = y
            total += abs(x)
        self.count += len(values)
        self.sum_abs += total

    def value(self):
        """Return the index so far (None until the filter exists)."""
        if self.sos is None and self._times and self.problem is None and len(self._times) >= 3:
            self._start()
        return None if self.count == 0 else self.sum_abs / self.count


class StampGaps:
    """
    Measurements lost, estimated from gaps in the stamps of a stream.

    The sample time is the median of the first ``learn`` positive steps; after that, a
    step longer than 1.5 sample times counts ``round(step / sample time) - 1`` lost
    samples. Steps back in time or of zero are not gaps.
    """

    def __init__(self, learn=16):
        self.learn = int(learn)
        self.lost = 0
        self.sample_step = None
        self._steps = []
        self._last = None

    def add(self, stamps_ns):
        """Take the next stamps (int64 ns, in arrival order)."""
        stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
        if not stamps_ns.size:
            return
        last, self._last = self._last, int(stamps_ns[-1])
        steps = np.diff(stamps_ns) if last is None else np.diff(stamps_ns, prepend=last)
        steps = steps[steps > 0]
        if self.sample_step is None:
            need = self.learn - len(self._steps)
            self._steps.extend(steps[:need].tolist())
            steps = steps[need:]
            if len(self._steps) < self.learn:
                return
            self.sample_step = sorted(self._steps)[len(self._steps) // 2]
        gaps = steps[steps > 1.5 * self.sample_step]
        if gaps.size:
            self.lost += int(np.sum(np.round(gaps / self.sample_step) - 1))


class _Decimated:
    """At most ``limit`` samples of a series: every ``stride``-th, stride doubling."""

    def __init__(self, limit):
        self.limit = max(int(limit), 2)
        self.stride = 1
        self.seen = 0
        self.times, self.values = [], []

    def add(self, time_ns, row):
        if self.seen % self.stride == 0:
            self.times.append(int(time_ns))
            self.values.append(row)
            if len(self.times) >= self.limit:
                self.times, self.values = self.times[::2], self.values[::2]
                self.stride *= 2
        self.seen += 1

    def add_batch(self, times_ns, rows):
        """Add samples at once: the samples :meth:`add` would keep, one call per halving."""
        k, m = 0, len(times_ns)
        while k < m:
            first = k + (-self.seen) % self.stride
            picks = np.arange(first, m, self.stride)
            room = self.limit - len(self.times)
            if picks.size < room:
                self._keep(times_ns, rows, picks)
                self.seen += m - k
                return
            picks = picks[:room]
            self._keep(times_ns, rows, picks)
            self.times, self.values = self.times[::2], self.values[::2]
            self.stride *= 2
            last = int(picks[-1])
            self.seen += last + 1 - k
            k = last + 1

    def arrays(self, columns):
        """Return the kept times (int64) and rows (``(n, columns)``; none: ``(0, columns)``)."""
        times = np.asarray(self.times, dtype=np.int64)
        if not times.size:
            return times, np.zeros((0, columns))
        return times, np.array(self.values, dtype=float).reshape(times.size, -1)

    def _keep(self, times_ns, rows, picks):
        self.times.extend(times_ns[picks].tolist())
        self.values.extend(rows[picks].copy())  # copies: the batch itself is not kept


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
        self._meas_columns = [meas.index(n) for n in names]
        self._ref_columns = [ref.index(n) for n in names]
        self.stats = [RunningStats() for _ in names]
        self.chattering = [CausalChattering(self.cutoff_hz) for _ in names]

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
        if not goals or n < 2 or np.any(times_ns[1:] < times_ns[:-1]) or (
                self.names is not None and max(self._meas_columns) >= position.shape[1]):
            for k in range(n):
                self.add_measurement(int(times_ns[k]), joint_names, position[k],
                                     None if effort is None else effort[k])
            return
        self.add_measurement(int(times_ns[0]), joint_names, position[0],
                             None if effort is None else effort[0])
        if max(self._meas_columns) >= position.shape[1]:
            for k in range(1, n):
                self.add_measurement(int(times_ns[k]), joint_names, position[k],
                                     None if effort is None else effort[k])
            return
        # The goal in force at each measurement (times ascending: the index only grows);
        # the timeline now starts with the goal in force at the first one, if any.
        activations = np.array([entry[0] for entry in self._timeline], dtype=np.int64)
        index = np.searchsorted(activations, times_ns, side='right') - 1
        values = np.asarray(position, dtype=float)[:, self._meas_columns]
        efforts = None
        if effort is not None:
            effort = np.asarray(effort, dtype=float)
            efforts = np.full(values.shape, np.nan)
            for j, c in enumerate(self._meas_columns):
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
        values = np.array([position[c] for c in self._meas_columns], dtype=float)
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
        self._score(t, values, reference, effort)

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
            values = np.array([position[c] for c in self._meas_columns], dtype=float)
            times = np.asarray(self._ref_times, dtype=np.int64)
            refs = np.array([v[self._ref_columns] for v in self._ref_values], dtype=float)
            if times[0] > t:
                self.left_out += 1
                continue
            reference = resample(times, refs, np.array([t], dtype=np.int64), interp)[0]
            if self.first_ns is None:
                self.first_ns = int(times[0])
            self._score(t, values, reference, effort)
            # Keep the reference samples still needed: from the last one at or before t.
            keep = int(np.searchsorted(times, t, side='right')) - 1
            if keep > 0:
                del self._ref_times[:keep], self._ref_values[:keep]

    # -- scoring ------------------------------------------------------------------------
    def _score(self, t, values, reference, effort):
        if reference is None or not np.any(np.isfinite(reference)):
            self.left_out += 1
            return
        error = reference - values
        for j, e in enumerate(error.tolist()):
            if math.isfinite(e):
                self.stats[j].add(e)
        self._plot.add(t, error)
        if effort is not None:
            row = np.array([effort[c] if c < len(effort) else np.nan
                            for c in self._meas_columns], dtype=float)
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
