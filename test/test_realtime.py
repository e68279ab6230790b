"""Wall-clock pacing and bounded latency statistics (no ROS, no timed assertions)."""

import os
import subprocess
import sys
import time

import numpy as np
from numpy.testing import assert_allclose
import pytest

from flexarm_control.realtime import (
    configure_realtime, cpu_wait_seconds, LatencyHistogram, Pacer, steal_seconds)


def test_pacer_deadlines_are_absolute():
    pacer = Pacer(1_000_000)
    pacer.start(now_ns=5_000)
    # Deadline k is start + k*Ts however late earlier waits were: no drift.
    assert [pacer.deadline(k) for k in (0, 1, 1000)] == [5_000, 1_005_000, 1_000_005_000]


def test_pacer_counts_a_deadline_already_past_as_late():
    pacer = Pacer(1_000_000)
    pacer.start(now_ns=0)  # deadline 0 lies far in the monotonic past
    lateness = pacer.wait(1)
    assert lateness > 0 and pacer.late == 1 and pacer.max_lateness_ns == lateness


def test_pacer_waits_until_its_deadline():
    pacer = Pacer(2_000_000, spin_ns=100_000)
    pacer.start()
    before = pacer.deadline(1)
    assert pacer.wait(1) >= 0
    assert time.monotonic_ns() >= before  # never returns early (load only makes it later)


@pytest.mark.parametrize('q', [50, 90, 99, 99.9])
def test_latency_histogram_percentiles_within_one_bin(q):
    rng = np.random.default_rng(3)
    values = rng.lognormal(mean=np.log(2e5), sigma=1.0, size=20000)  # ns, 0.2 ms median
    hist = LatencyHistogram()
    for v in values:
        hist.add(v)
    # One bin at 200 per decade is a factor 10**(1/200) = 1.0116 wide.
    assert_allclose(hist.percentile(q), np.percentile(values, q), rtol=0.012)
    assert hist.count == values.size
    assert hist.max_ns == int(values.max())
    assert_allclose(hist.mean(), np.mean(values.astype(np.int64)), rtol=1e-12)


def test_latency_histogram_clamps_out_of_range_and_resets():
    hist = LatencyHistogram(low_ns=1e3, high_ns=1e6)
    hist.add(10)        # below the range: first bin
    hist.add(5e9)       # above: last bin, max exact
    assert hist.counts[0] == 1 and hist.counts[-1] == 1
    assert hist.percentile(100) == 5e9
    hist.reset()
    assert hist.count == 0 and np.isnan(hist.percentile(50)) and np.isnan(hist.mean())


def test_configure_realtime_reports_refusals_instead_of_raising():
    notices = configure_realtime(cpus=[10 ** 6])  # no such CPU
    assert len(notices) == 1 and 'CPU affinity' in notices[0]
    with pytest.raises(ValueError, match='gc_mode'):
        configure_realtime(gc_mode='sometimes')


def test_steal_seconds_reads_the_eighth_value_of_the_cpu_line(tmp_path):
    stat = tmp_path / 'stat'
    stat.write_text('cpu  10 0 5 900 2 0 1 250 0 0\ncpu0 5 0 2 450 1 0 0 125 0 0\n')
    assert_allclose(steal_seconds(str(stat)), 250 / os.sysconf('SC_CLK_TCK'), rtol=1e-15)
    stat.write_text('cpu  10 0 5 900 2 0 1\n')  # a kernel that counts no steal
    assert steal_seconds(str(stat)) is None
    assert steal_seconds(str(tmp_path / 'missing')) is None


@pytest.mark.skipif(not os.path.exists('/proc/stat'), reason='not Linux')
def test_steal_seconds_of_this_machine_never_decreases():
    first = steal_seconds()
    assert first is not None and first >= 0
    assert steal_seconds() >= first


def test_cpu_wait_seconds_reads_the_run_queue_time_of_a_thread(tmp_path):
    (tmp_path / 'thread-self').mkdir()
    (tmp_path / 'thread-self' / 'schedstat').write_text('81406580 714562 44\n')
    (tmp_path / 'self' / 'task' / '12').mkdir(parents=True)
    (tmp_path / 'self' / 'task' / '12' / 'schedstat').write_text('5 2500000000 3\n')
    assert_allclose(cpu_wait_seconds(proc=str(tmp_path)), 714562e-9, rtol=1e-15)
    assert_allclose(cpu_wait_seconds(12, proc=str(tmp_path)), 2.5, rtol=1e-15)
    assert cpu_wait_seconds(13, proc=str(tmp_path)) is None


@pytest.mark.skipif(not os.path.exists('/proc/thread-self/schedstat'),
                    reason='the kernel keeps no schedstat')
def test_cpu_wait_of_a_thread_sharing_its_cpu_with_a_busy_process_grows():
    # This thread and a busy child pinned to one CPU: the kernel makes them take turns,
    # so each waits about half the time. Load elsewhere only makes the wait longer.
    cpu = min(os.sched_getaffinity(0))
    before = os.sched_getaffinity(0)
    child = subprocess.Popen(
        [sys.executable, '-c', 'import os, sys, time\n'
         f'os.sched_setaffinity(0, {{{cpu}}}); print("go", flush=True)\n'
         'end = time.monotonic() + 1.0\nwhile time.monotonic() < end: pass'],
        stdout=subprocess.PIPE, text=True)
    try:
        os.sched_setaffinity(0, {cpu})
        assert child.stdout.readline().strip() == 'go'
        start = cpu_wait_seconds()
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            pass
        waited = cpu_wait_seconds() - start
    finally:
        os.sched_setaffinity(0, before)
        child.kill()
        child.wait()
        child.stdout.close()
    assert waited > 0.03
