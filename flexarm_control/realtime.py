"""
Wall-clock pacing and optional real-time scheduling of a process (no ROS).

:class:`Pacer` waits for absolute deadlines ``start + k*Ts`` on the monotonic clock, so
the sample clock never drifts however late one wake-up was (a late sample is counted, the
next deadline stays where it was). :func:`configure_realtime` applies what
ros2_control's controller_manager offers and the OS permits: SCHED_FIFO priority, CPU
affinity, the interpreter's thread switch interval (a thread waking for its deadline gets
the GIL within it) and garbage-collector control; each request the OS refuses gives a
one-line notice instead of an error. :func:`paused_gc` pauses the collector over a loop
that makes many small objects. :func:`steal_seconds` reads the CPU time a hypervisor took
from this virtual machine, which no setting inside the guest gets back, and
:func:`cpu_wait_seconds` how long a thread was ready to run but not running (other threads
on its CPU, which a higher priority gets back, or a VM's vCPU waking).
"""

import contextlib
import ctypes
import ctypes.util
import gc
import math
import os
import sys
import time

import numpy as np

_PR_SET_TIMERSLACK = 29


def _set_timer_slack(ns):
    """Ask Linux for ``ns`` of timer slack (default 50 us) so sleeps end on time."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library('c'), use_errno=True)
        return libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


class Pacer:
    """
    Absolute deadlines ``start_ns + k*period_ns`` on ``time.monotonic_ns``.

    Parameters
    ----------
    period_ns : int
        Sample period, ns.
    spin_ns : int
        The last part of each wait is spent polling the clock instead of sleeping (the
        scheduler's wake-up jitter is larger than a 1 kHz loop tolerates); 0 sleeps only.

    """

    def __init__(self, period_ns, spin_ns=0):
        self.period_ns = int(period_ns)
        self.spin_ns = int(spin_ns)
        self.start_ns = None
        self.late = 0  # deadlines already past when waited for
        self.max_lateness_ns = 0
        _set_timer_slack(1000)

    def start(self, now_ns=None):
        """Set deadline 0 to now."""
        self.start_ns = time.monotonic_ns() if now_ns is None else int(now_ns)

    def deadline(self, k):
        """Return the monotonic time of deadline ``k``, ns."""
        return self.start_ns + k * self.period_ns

    def wait(self, k):
        """Wait for deadline ``k``; return how late it was reached, ns (>= 0)."""
        target = self.deadline(k)
        now = time.monotonic_ns()
        if now >= target:
            lateness = now - target
            if lateness > self.period_ns // 10:
                self.late += 1
            self.max_lateness_ns = max(self.max_lateness_ns, lateness)
            return lateness
        remaining = target - now - self.spin_ns
        if remaining > 0:
            time.sleep(remaining * 1e-9)
        while time.monotonic_ns() < target:
            pass
        lateness = time.monotonic_ns() - target
        self.max_lateness_ns = max(self.max_lateness_ns, lateness)
        return lateness


def configure_realtime(priority=0, cpus=(), switch_interval=0.0, gc_mode='default'):
    """
    Apply the real-time settings the OS permits to the calling thread/process.

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority 1..99 for the calling thread (0: leave the scheduler alone).
    cpus : sequence of int
        CPU affinity of the process (empty: leave it).
    switch_interval : float
        ``sys.setswitchinterval`` in s (0: leave Python's 5 ms default).
    gc_mode : {'default', 'freeze', 'disable'}
        ``freeze`` moves every object allocated so far out of the collector's view (the
        start-up's objects are never scanned again); ``disable`` turns automatic collection
        off (the loop allocates little; reference counting frees the rest).

    Returns
    -------
    list of str
        One notice per setting that was refused (empty when everything was applied).

    """
    notices = []
    if switch_interval > 0:
        sys.setswitchinterval(switch_interval)
    if cpus:
        try:
            os.sched_setaffinity(0, set(int(c) for c in cpus))
        except (OSError, ValueError) as exc:
            notices.append(f'CPU affinity {list(cpus)} not applied: {exc}')
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        except (OSError, AttributeError) as exc:
            notices.append(f'SCHED_FIFO priority {priority} not permitted here ({exc}); '
                           'running with the default scheduler')
    if gc_mode == 'freeze':
        gc.collect()
        gc.freeze()
    elif gc_mode == 'disable':
        gc.collect()
        gc.freeze()
        gc.disable()
    elif gc_mode != 'default':
        raise ValueError(f"gc_mode must be default, freeze or disable (got {gc_mode!r})")
    return notices


def steal_seconds(stat_path='/proc/stat'):
    """
    Return the CPU time the hypervisor has taken from this machine so far, s (or None).

    On a virtual machine, a vCPU the host gives to another guest stops running whatever
    its scheduling priority; Linux counts that time as *steal* (the eighth value of the
    ``cpu`` line of ``/proc/stat``, summed over CPUs, in ``USER_HZ`` ticks, so 10 ms steps
    on most kernels). Steal that grows during a real-time run is the share of its late
    wake-ups no setting inside the guest removes.

    Parameters
    ----------
    stat_path : str
        The file to read (a test gives its own).

    Returns
    -------
    float or None
        Seconds of steal summed over every CPU since boot; None where the file or the value
        does not exist (not Linux, a kernel older than 2.6.11).

    """
    try:
        with open(stat_path) as f:
            fields = f.readline().split()
        if fields[0] != 'cpu' or len(fields) < 9:
            return None
        return int(fields[8]) / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError):
        return None


def cpu_wait_seconds(thread_id=None, proc='/proc'):
    """
    Return how long a thread has been ready to run but waiting for a CPU, s (or None).

    The second value of Linux's ``schedstat`` of the thread: time spent on a run queue
    between a wake-up and running. It grows when other threads held the CPU (what a
    SCHED_FIFO priority removes) and, in a virtual machine, while the idle vCPU the thread
    was woken on waited for the host to run it again (a lone thread sleeping to 1 ms
    deadlines on this project's idle VM: 3-4 us a wake-up). Time the host took from a
    running vCPU is not in it (:func:`steal_seconds`).

    Parameters
    ----------
    thread_id : int, optional
        The thread's native id (``threading.get_native_id()``) in this process; the
        calling thread if None.
    proc : str
        Where procfs is mounted (a test gives its own folder).

    Returns
    -------
    float or None
        Seconds since the thread started; None where the kernel keeps no schedstat.

    """
    path = f'{proc}/thread-self/schedstat' if thread_id is None else \
        f'{proc}/self/task/{int(thread_id)}/schedstat'
    try:
        with open(path) as f:
            return int(f.read().split()[1]) * 1e-9
    except (OSError, ValueError, IndexError):
        return None


@contextlib.contextmanager
def paused_gc():
    """
    Pause Python's cyclic garbage collector while many small objects are made.

    Every few hundred allocations the collector walks the youngest objects, and now and
    then all of them: in a process that holds many (a Dask worker with matplotlib loaded:
    110k), a plain-loop flywheel run took 40 % longer with it on (measured 2026-12-22), and
    reading 60k bag rows more than twice as long. Rows, samples and messages form no
    cycles (reference counting frees them), so nothing is lost by collecting afterwards.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


class LatencyHistogram:
    """
    Latencies in bounded memory: log-spaced bins, exact count, sum and maximum.

    A robot runs for hours at 1 kHz; a list of every latency would grow without end. The
    bins (``bins_per_decade`` per factor of ten from ``low_ns`` to ``high_ns``) give any
    percentile to within one bin's width (about 1.2 % at 200 per decade); values outside
    the range fall into the end bins, the maximum stays exact.

    Parameters
    ----------
    low_ns, high_ns : float
        The binned range, ns.
    bins_per_decade : int
        Resolution.

    """

    def __init__(self, low_ns=1e3, high_ns=1e10, bins_per_decade=200):
        self._log_low = np.log10(low_ns)
        self._per_decade = bins_per_decade
        self._n_bins = int(round((np.log10(high_ns) - self._log_low) * bins_per_decade))
        self.counts = np.zeros(self._n_bins, dtype=np.int64)
        self.reset()

    def reset(self):
        """Forget every value."""
        self.counts[:] = 0
        self.count = 0
        self.total_ns = 0
        self.max_ns = 0

    def add(self, latency_ns):
        """Add one latency, ns."""
        value = max(int(latency_ns), 1)
        self.count += 1
        self.total_ns += value
        self.max_ns = max(self.max_ns, value)
        i = int((math.log10(value) - self._log_low) * self._per_decade)  # not np: 10x
        self.counts[min(max(i, 0), self._n_bins - 1)] += 1

    def percentile(self, q):
        """Return the ``q``-th percentile, ``q`` in 0..100, ns (the bin's geometric centre)."""
        if not self.count:
            return float('nan')
        if q >= 100:
            return float(self.max_ns)
        rank = q / 100.0 * self.count
        i = int(np.searchsorted(np.cumsum(self.counts), max(rank, 1), 'left'))
        centre = 10 ** (self._log_low + (i + 0.5) / self._per_decade)
        return float(min(centre, self.max_ns))

    def mean(self):
        """Return the mean, ns."""
        return self.total_ns / self.count if self.count else float('nan')
