"""
Running statistics of a stream, for the live evaluation (:mod:`.streaming_metrics`).

Each takes samples as they come and holds a bounded state: :class:`RunningStats` (max |e|,
sum of squares, Welford's mean and variance of e and |e|), :class:`CausalChattering` (the
chattering index with a causal Butterworth), :class:`StampGaps` (messages lost, from gaps
in the stamps) and the decimated copy of a series kept for the plots.
"""

import math

import numpy as np

from flexarm_control.evaluation.highpass import butter_highpass, sosfilt
from flexarm_control.evaluation.metrics import ErrorStats

__all__ = ['RunningStats', 'CausalChattering', 'StampGaps']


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
            out, state = sosfilt(self.sos, values[k:], self.state)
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
        self.sos = butter_highpass(self.order, self.cutoff_hz, 1.0 / self.sample_time)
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
