"""
The executor loop every flexarm node process runs (``node_main.spin_nodes``).

It must end on a stop request, a shutdown, or when every node has finished; an exception
from a callback must reach the caller (an unbounded EventsExecutor call hung on one); and
it must not grow the process while it runs (one bounded call every 50 ms kept 24 bytes
each: 55 MB a day).
"""

import contextlib
import gc
import subprocess
import sys
import threading
import time

import pytest
from rclpy.executors import ExternalShutdownException

from flexarm_control.ros_interface import node_main
from flexarm_control.ros_interface.node_main import make_executor, spin_nodes


class _CountedFinish:
    """Wraps a node: ``finished()`` is asked by the loop; True from the ``n``-th time on."""

    def __init__(self, node, n):
        self.node, self.n, self.asked = node, n, 0

    def finished(self):
        self.asked += 1
        return self.asked >= self.n


def _blocks_kept_by_a_loop(context, checks):
    import rclpy
    node = rclpy.create_node('spin_loop_memory', context=context)
    counted = _CountedFinish(node, checks)
    node.finished = counted.finished
    gc.collect()
    before = sys.getallocatedblocks()
    spin_nodes([node], executor=make_executor('events', context=context), check_period=0.001)
    gc.collect()
    kept = sys.getallocatedblocks() - before
    node.destroy_node()
    return kept, counted.asked


def test_the_events_loop_keeps_no_memory_per_check(context):
    _blocks_kept_by_a_loop(context, 20)  # first use: imports, caches, logger
    short, asked_short = _blocks_kept_by_a_loop(context, 100)
    long, asked_long = _blocks_kept_by_a_loop(context, 1000)
    more = asked_long - asked_short
    assert more >= 900
    # One bounded EventsExecutor call per check kept one block each: 900 more here.
    assert long - short < 0.1 * more, (short, long, more)


def _from_another_thread_once_spinning(node, action):
    """Run ``action`` in a new thread once ``node``'s executor has run a callback."""
    from rclpy.clock import Clock, ClockType
    started = []

    def once():
        if not started:
            started.append(threading.Thread(target=action))
            started[0].start()
    node.create_timer(0.05, once, clock=Clock(clock_type=ClockType.STEADY_TIME))


def test_a_stop_request_ends_the_events_loop_within_a_few_periods(context, monkeypatch):
    import rclpy
    monkeypatch.setattr(node_main, 'EVENTS_CALL_BOUND_S', 30.0)
    node = rclpy.create_node('spin_loop_stop', context=context)

    class Flag:
        value = False

        def __bool__(self):
            return self.value
    stop = Flag()
    _from_another_thread_once_spinning(node, lambda: setattr(stop, 'value', True))
    t0 = time.monotonic()
    spin_nodes([node], executor=make_executor('events', context=context), stop=stop)
    elapsed = time.monotonic() - t0
    node.destroy_node()
    assert stop.value
    # Ended by the loop's timer, not by the call's 30 s bound (load may slow the timer).
    assert elapsed < 15.0, elapsed


def test_a_shutdown_from_another_thread_ends_the_events_loop(context, monkeypatch):
    import rclpy
    monkeypatch.setattr(node_main, 'EVENTS_CALL_BOUND_S', 30.0)
    node = rclpy.create_node('spin_loop_shutdown', context=context)
    _from_another_thread_once_spinning(node, context.shutdown)
    t0 = time.monotonic()
    # The exception is what rclpy's executors raise on it (run_nodes takes it as an end).
    with contextlib.suppress(ExternalShutdownException):
        spin_nodes([node], executor=make_executor('events', context=context))
    elapsed = time.monotonic() - t0
    assert not context.ok()
    # The shutdown removes the loop's timer from the executor: its hook ends the call.
    assert elapsed < 15.0, elapsed


RAISING_CALLBACK = '''
import sys, time
import rclpy
from rclpy.clock import Clock, ClockType
from flexarm_control.ros_interface import node_main
node_main.EVENTS_CALL_BOUND_S = 1000.0  # far beyond the test's deadline
rclpy.init(domain_id=int(sys.argv[1]))
node = rclpy.create_node('spin_loop_raises')
def tick():
    raise RuntimeError('the callback raised')
node.create_timer(0.2, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
try:
    node_main.spin_nodes([node], executor=node_main.make_executor('events'))
except RuntimeError as exc:
    print('raised:', exc, flush=True)
'''


@pytest.mark.parametrize('kind', ['events', 'single'])
def test_a_raising_callback_ends_the_loop_with_its_exception(kind, tmp_path):
    from conftest import unique_domain_id
    script = tmp_path / 'raises.py'
    script.write_text(RAISING_CALLBACK.replace("make_executor('events')",
                                               f'make_executor({kind!r})'))
    proc = subprocess.Popen([sys.executable, str(script), str(unique_domain_id())],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # A hung loop spins at 100 % CPU and ignores SIGTERM: only the kill ends it.
        out, _ = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f'the loop did not end on the exception within 120 s:\n{out}')
    assert 'raised: the callback raised' in out, out
