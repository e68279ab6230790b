"""
The Jazzy ``main`` pattern shared by every flexarm node executable, and the executor loop.

Every node runs under :func:`run_nodes`: ``rclpy.init``, build the nodes, spin them on one
executor until shutdown or until they say they have finished, always clean up. One node
per process is the ``ros2 run`` case; several nodes in one process (the node container,
:mod:`flexarm_control.nodes.node_container`) share the executor, as ros2_control's
controller_manager hosts its controllers.

The executor is rclpy's ``EventsExecutor`` by default (``FLEXARM_EXECUTOR=single`` selects
the ``SingleThreadedExecutor``): measured in ``docs/performance.md``, it dispatches a
callback several times faster. It runs its callbacks in C++ inside one
``spin_until_future_complete`` call (a third less CPU per callback than a ``spin_once``
call each) until a steady timer of the loop, every ``check_period``, sees a stop request,
a shutdown or every node finished and completes the call's future. The call has a timeout
all the same (:data:`EVENTS_CALL_BOUND_S`): without one, the EventsExecutor hung at 100 %
CPU, deaf to SIGTERM, once a callback raised (issue 10); with one, the exception reaches
this loop. It is long because each call keeps 24 bytes that are never freed (rclpy 7.1.5,
measured: one allocated block a call): the loop of before, one call every 50 ms, grew a
node process by 55 MB a day.

SIGINT and SIGTERM stop the loop (:class:`StopRequest`): the nodes are closed and
destroyed and the process exits 0, without a traceback, however many signals arrive.
A node may offer ``finished() -> bool``; the process exits once every node offering it
says so (the simulator at the end of its run, the recorder once it has every expected
message). A node with ``close()`` has it called before it is destroyed (the recorder
closes its bag).

A user's mistake is one line and an exit code, never a traceback or a silent ignore
(:func:`run_nodes`): a ``--params-file`` is checked before rcl parses it
(:mod:`flexarm_control.params_file`: missing, unreadable, invalid YAML, not a parameter
file, a list mixing types), other ROS arguments rcl refuses are said without rcl's
source locations, and once a node is built every override the file (or ``-p``) gave it is
checked against what the node declared (``parameters.check_overrides``: ``gains: 5.0`` where
``gains`` is a group, ``sample_time: {x: 1}`` where it is one value). Exit code 2 for
those (usage), the node's own code for its errors (1 for a bad bag).
"""

import atexit
import contextlib
import faulthandler
import gc
import os
import re
import signal
import sys
import tempfile
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from flexarm_control.params_file import (
    load_params_file, params_file_arguments, ParamsFileError)
from flexarm_control.ros_interface.dds_profile import use_flexarm_profile
from flexarm_control.ros_interface.parameters import check_overrides, ParameterError
from flexarm_control.user_errors import describe_os_error, UsageError

USAGE_ERROR = 2

EXECUTORS = ('events', 'single')


def make_executor(kind=None, context=None):
    """
    Return the executor of a flexarm process.

    Parameters
    ----------
    kind : {'events', 'single'}, optional
        Default: the ``FLEXARM_EXECUTOR`` environment variable, else ``'events'``.
    context : rclpy.context.Context, optional
        The context the executor serves (default: the global one).

    """
    kind = kind or os.environ.get('FLEXARM_EXECUTOR', 'events')
    if kind not in EXECUTORS:
        raise ParameterError(f'FLEXARM_EXECUTOR must be one of {", ".join(EXECUTORS)} '
                             f'(got {kind!r})')
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def _all_finished(nodes):
    flags = [node.finished() for node in nodes if hasattr(node, 'finished')]
    return bool(flags) and all(flags)


def stop_requested():
    """Return True once this process was asked to stop (SIGINT/SIGTERM)."""
    return bool(_STOP)


class StopRequest:
    """
    SIGINT/SIGTERM turned into a flag the spin loop reads, never into an exception.

    rclpy's own handlers raise KeyboardInterrupt wherever the main thread happens to be
    (in a callback, in ``destroy_node`` when a terminal's Ctrl-C and ``ros2 launch`` send
    two signals), which then prints a traceback and exits 1. Here the first signal asks the
    loop to stop, and any later one, during clean-up included, is only noted.
    """

    def __init__(self):
        self.signal = None

    def install(self):
        """Install the handlers (main thread only; elsewhere, e.g. in a test, do nothing)."""
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, self._handle)
        except ValueError:
            return False
        return True

    def ignore_further(self):
        """
        Ignore SIGINT/SIGTERM from now on (the process is exiting).

        The interpreter's finalization puts a Python-level handler back to the default
        (terminate: exit code -2) but leaves an ignored signal ignored.
        """
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, signal.SIG_IGN)
        except ValueError:
            pass

    def _handle(self, signum, frame):
        if self.signal is None:
            self.signal = signum

    def __bool__(self):
        return self.signal is not None


# Signals are process-wide: so is the request (a retrying publisher gives up on it too).
_STOP = StopRequest()


#: The longest single ``spin_until_future_complete`` call of the EventsExecutor, s. The loop
#: ends it sooner (its timer completes the call's future); the bound is there because an
#: unbounded call hangs on a callback's exception, and it is long because each call leaks
#: a little (the module's docstring).
EVENTS_CALL_BOUND_S = 60.0


class _LoopEnd:
    """The future that ends the EventsExecutor's call, and what completes it."""

    def __init__(self, should_end):
        self.future = Future()
        self._should_end = should_end

    def check(self):
        """Timer callback: end the call if the loop should end."""
        if not self.future.done() and self._should_end():
            self.end()

    def end(self):
        """Context shutdown hook (it may not ask ``context.ok()``: the context is locked)."""
        if not self.future.done():
            self.future.set_result(True)  # its done callback stops the executor's loop


def spin_nodes(nodes, executor=None, timeout_sec=0.1, check_period=0.05, stop=None):
    """
    Spin ``nodes`` on one executor until shutdown, a stop request, or all have finished.

    Whether they have finished is asked every ``check_period`` seconds, not after every
    callback (the check would cost more than many of them). ``stop`` (a
    :class:`StopRequest`) ends the loop within ``check_period`` (the EventsExecutor) or at
    the next callback or within ``timeout_sec`` (rclpy's Python executors).
    """
    executor = executor or make_executor(context=nodes[0].context)
    context = nodes[0].context

    def should_end():
        return bool(stop) or not context.ok() or _all_finished(nodes)
    loop_end = timer = None
    if not isinstance(executor, Executor):
        loop_end = _LoopEnd(should_end)
        # Steady: a node on simulated time may see no /clock before its run starts.
        timer = nodes[0].create_timer(check_period, loop_end.check,
                                      clock=Clock(clock_type=ClockType.STEADY_TIME))
        context.on_shutdown(loop_end.end)  # held weakly: loop_end lives until the end
    for node in nodes:
        executor.add_node(node)
    try:
        if loop_end is not None:
            while not loop_end.future.done() and not should_end():
                executor.spin_until_future_complete(
                    loop_end.future, timeout_sec=EVENTS_CALL_BOUND_S)
        else:
            # rclpy's Python executors: one callback (or the timeout) per call.
            next_check = 0.0
            while not stop:
                now = time.monotonic()
                if now >= next_check:
                    if should_end():
                        break
                    next_check = now + check_period
                executor.spin_once(timeout_sec=timeout_sec)
    finally:
        for node in nodes:
            executor.remove_node(node)
        shutdown = getattr(executor, 'shutdown', None)
        if shutdown is not None:
            shutdown()
        if timer is not None:
            nodes[0].destroy_timer(timer)


def _fatal(name, text):
    """Log one FATAL line (newlines folded: one error, one line)."""
    rclpy.logging.get_logger(name).fatal(' '.join(str(text).split()))


def _rcl_message(exc):
    """Return rcl's refusal of the arguments without its source locations."""
    text = re.sub(r',? at (/\S+|\S+\.c):\d+', '', str(exc))
    text = re.sub(r'^failed to initialize rcl: ', '', ' '.join(text.split()))
    text = re.sub(r'^Failed to parse ROS arguments: ', '', text)
    return f'invalid ROS arguments: {text}'


@contextlib.contextmanager
def _stderr_held():
    """
    Hold what C code writes to stderr meanwhile; yield a dict whose ``'text'`` it gets.

    rcl logs "Failed to parse global arguments" itself before raising; holding it lets
    the caller print one line instead of two, and put back anything else.
    """
    held = {'text': ''}
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        yield held
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield held
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            held['text'] = tmp.read().decode('utf-8', errors='replace')


def _init(args, own_handlers):
    """``rclpy.init`` with rcl's refusal of the arguments as a :class:`UsageError`."""
    use_flexarm_profile()  # read by Fast DDS as rclpy.init creates the participant
    with _stderr_held() as held:
        try:
            rclpy.init(args=args, signal_handler_options=(
                SignalHandlerOptions.NO if own_handlers else None))
            error = None
        except _rclpy.RCLError as exc:
            error = exc
    lines = held['text'].splitlines(keepends=True)
    if error is not None:
        lines = [x for x in lines if 'Failed to parse global arguments' not in x]
    if lines:
        sys.stderr.write(''.join(lines))
        sys.stderr.flush()
    if error is not None:
        raise UsageError(_rcl_message(error))


def _from_file(text, files):
    """Prefix a refusal with the params file that set the parameter it names, if any."""
    match = re.match(r'parameters? ([\w./]+)', text)
    if match is None:
        return text
    name = match.group(1)
    for params in files:
        names = params.names()
        if name in names or any(n.startswith(name + '.') or name.startswith(n + '.')
                                for n in names):
            return f'{params.path}: {text}'
    return text


def check_ros_arguments(argv, name):
    """
    Check the ROS arguments of ``argv`` as rcl will; return 0, or 2 after one FATAL line.

    For a process that reads its own arguments before :func:`run_nodes` does (the node
    container strips the ROS arguments first, which makes rcl parse the params files).
    """
    try:
        for path in params_file_arguments(argv):
            load_params_file(path)
        with _stderr_held() as held:
            try:
                remove_ros_args(argv)
                error = None
            except _rclpy.RCLError as exc:
                error = exc
    except ParamsFileError as exc:
        _fatal(name, exc)
        return USAGE_ERROR
    lines = [x for x in held['text'].splitlines(keepends=True)
             if error is None or 'Failed to parse' not in x]
    if lines:
        sys.stderr.write(''.join(lines))
    if error is not None:
        _fatal(name, _rcl_message(error))
        return USAGE_ERROR
    return 0


def run_nodes(node_factories, name, args=None, errors=(), error_code=USAGE_ERROR):
    """
    Init, build the nodes, spin them on one executor, always clean up; return the exit code.

    Parameters
    ----------
    node_factories : sequence of callable
        Each returns one node (its constructor validates the parameters).
    name : str
        Logger name for errors raised before the nodes exist.
    args : list of str, optional
        Command-line arguments for ``rclpy.init`` (default ``sys.argv``).
    errors : tuple of exception types
        Besides :class:`ParameterError` and ``OSError``, errors reported as one line with
        ``error_code``.
    error_code : int
        Exit code for a refused parameter or one of ``errors``.

    Returns
    -------
    int
        0; 2 after a refused params file or ROS argument; ``error_code`` after a refused
        parameter or one of ``errors`` (each logged as one FATAL line).

    """
    try:
        files = [load_params_file(path)
                 for path in params_file_arguments(sys.argv if args is None else args)]
    except ParamsFileError as exc:
        _fatal(name, exc)
        return USAGE_ERROR
    stop = _STOP
    own_handlers = stop.install()
    try:
        _init(args, own_handlers)
    except UsageError as exc:
        _fatal(name, exc)
        if own_handlers:
            stop.ignore_further()
        return USAGE_ERROR
    nodes = []
    code = 0
    try:
        for factory in node_factories:
            if stop:
                break
            nodes.append(factory())
            check_overrides(nodes[-1])
        if nodes:
            spin_nodes(nodes, stop=stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterError,) + tuple(errors) as exc:
        text = describe_os_error(exc) if isinstance(exc, OSError) else str(exc)
        _fatal(name, _from_file(text, files))
        code = error_code
    except OSError as exc:  # a path a parameter named: one line, not a traceback
        _fatal(name, describe_os_error(exc))
        code = error_code
    finally:
        for node in reversed(nodes):
            close = getattr(node, 'close', None)
            if close is not None:
                close()  # unbounded: the recorder finishes its bag whatever it takes
            with _teardown_deadline():
                node.destroy_node()
        with _teardown_deadline():
            rclpy.try_shutdown()
        if own_handlers:
            stop.ignore_further()
        _exit_without_final_collections()
    return code


#: How long destroying a node, or the shutdown, may take before the process ends itself, s.
TEARDOWN_DEADLINE_S = 15.0


@contextlib.contextmanager
def _teardown_deadline():
    """
    End the process (exit 1, every thread's stack on stderr) if the block never ends.

    Seen with Fast DDS 2.14: ``destroy_node()`` deadlocked in the DDS participant's
    teardown while a peer left (``docs/integration.md`` section 6). rclpy holds the GIL
    there, so no Python code, signal handler included, runs again; faulthandler's timer is
    a thread of its own in C. Longer than ``flexarm run``'s and ``ros2 launch``'s own
    bounds (10 s), which then kill the process first; this ends a node under a bare
    ``ros2 run`` that Ctrl-C could not stop. No deadline where there is no stderr file
    descriptor to write the stacks to.
    """
    try:
        faulthandler.dump_traceback_later(TEARDOWN_DEADLINE_S, exit=True,
                                          file=sys.__stderr__)
    except (AttributeError, OSError, ValueError):  # no stderr, or not a file descriptor
        yield
        return
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


def _exit_without_final_collections():
    """
    Let the interpreter's exit skip its garbage collections (registered once).

    The nodes are closed and destroyed by now; what the exit would collect is the message
    type stores' classes (rosbags', rosidl's), and collecting them made a recorder take
    0.6-1.0 s to exit, a controller 0.2 s (``benchmarks/run_end_timing.py``). Everything
    else still happens: modules are torn down, rcl and the DDS participant are finalized
    (peers see it leave at once). Only at exit (``atexit``), so a process that goes on
    after :func:`run_nodes` (a test) keeps collecting.
    """
    if gc.freeze not in _AT_EXIT:
        _AT_EXIT.append(gc.freeze)
        atexit.register(gc.freeze)


_AT_EXIT = []


def run_node(node_factory, name, args=None, errors=(), error_code=USAGE_ERROR):
    """Run one node in this process (see :func:`run_nodes`)."""
    return run_nodes([node_factory], name, args, errors, error_code)
