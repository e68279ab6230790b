"""
Run many tasks on Dask and hand each result back as it completes.

A task that raises is reported with its error and the others go on; a worker that dies
(killed, out of memory, its machine gone) has its tasks re-run on the others by the
scheduler, so the results are those of a serial run. Nothing here knows what a task does
(:mod:`flexarm_control.experiments.execution` makes one of each run).
"""

import collections
from dataclasses import dataclass
import math
import time
import uuid

from flexarm_control.progress import ProgressBar

from .engine import open_client

__all__ = ['run_tasks', 'RunFailure', 'RunFailures', 'TaskProgress']


@dataclass
class RunFailure:
    """A run that did not complete: its name and the error, in one line."""

    name: str
    error: str

    def __str__(self):
        return f'{self.name}: {self.error}'


class RunFailures(RuntimeError):
    """Some runs failed (every other run completed and was handed back)."""

    def __init__(self, failures):
        self.failures = list(failures)
        lines = '\n'.join(f'  {f}' for f in self.failures)
        super().__init__(f'{len(self.failures)} run(s) failed:\n{lines}')


class TaskProgress:
    """
    Progress over the tasks: one bar (done / running / failed) or one line per task.

    ``progress`` is True (the bar, :class:`flexarm_control.progress.ProgressBar`), a
    callable (one line per finished task, for logs) or None/False (silent).
    """

    def __init__(self, total, progress, label='runs'):
        self.total, self.done, self.failed = total, 0, 0
        self._lines = progress if callable(progress) else None
        self._bar = None
        self._t0 = time.monotonic()
        self._running, self._asked = 0, -math.inf
        if progress is True:
            self._bar = ProgressBar(total, label, unit='run', enabled=True, leave=True)

    def update(self, name, running, failed=False):
        """
        Count a finished task.

        ``running``: a callable returning the tasks being processed now, asked only where a
        bar shows it and at most twice a second (each ask is a scheduler round trip).
        """
        self.done += 1
        self.failed += bool(failed)
        if self._bar is not None:
            now = time.monotonic()
            if now - self._asked >= 0.5 or self.done == self.total:
                self._running, self._asked = running(), now
            self._bar.set_postfix(running=self._running, failed=self.failed)
            self._bar.update(1)
        elif self._lines is not None:
            state = 'FAILED ' if failed else ''
            self._lines(f'[{self.done}/{self.total}] {state}{name} '
                        f'({time.monotonic() - self._t0:.0f} s)')

    def close(self):
        """End the bar."""
        if self._bar is not None:
            self._bar.close()


def _running(client):
    # Tasks the workers hold, at most one per thread (the rest wait in a worker's queue).
    try:
        threads = client.nthreads()
        return sum(min(len(keys), threads.get(worker, 1))
                   for worker, keys in client.processing().items())
    except Exception:  # noqa: B902 - a count for the bar, never worth a failure
        return -1


def run_tasks(tasks, on_result, cluster='local', progress=True, raise_failures=True,
              label='runs', in_flight=None):
    """
    Run tasks on a Dask cluster; hand each result to ``on_result`` as it completes.

    Parameters
    ----------
    tasks : sequence of (name, function, args)
        One task each: ``function(*args)`` runs in a worker process (the function and its
        arguments are pickled there: module-level functions, picklable values).
    on_result : callable(index, result)
        Called in the calling thread as each task completes (in completion order), with
        the task's position in ``tasks``.
    cluster : str or distributed.Client
        ``local``, ``local:N``, ``tcp://HOST:PORT`` (:mod:`.engine`) or an open Client.
    progress : bool or callable(str) or None
        The progress bar (True), one line per finished task (a callable), or nothing.
    raise_failures : bool
        After every task has ended, raise :class:`RunFailures` if any failed (else return
        them).
    label : str
        The progress bar's label.
    in_flight : int or 'threads', optional
        At most this many tasks on the cluster at once (``'threads'``: one per worker
        thread), the next submitted as one ends, so it goes to the first worker that is
        free. Default: all at once, and the scheduler places them; it assigns tasks that
        each have their own name to workers as they arrive, so with few long tasks (a
        study's figures) one worker may still hold two while another idles.

    Returns
    -------
    list of RunFailure
        The tasks that failed (empty when all completed).

    """
    from distributed import as_completed
    tasks = list(tasks)
    failures = []
    if not tasks:
        return failures
    bar = TaskProgress(len(tasks), progress, label)
    try:
        with open_client(cluster) as client:
            futures = {}
            waiting = collections.deque(enumerate(tasks))

            def submit():  # the next task, or None when none is left
                if not waiting:
                    return None
                index, (name, function, args) = waiting.popleft()
                future = client.submit(function, *args, key=f'{name}-{uuid.uuid4().hex[:8]}',
                                       pure=False)
                futures[future] = (index, name)
                return future
            limit = len(tasks) if in_flight is None else (
                sum(client.nthreads().values()) if in_flight == 'threads' else int(in_flight))
            first = [submit() for _ in range(max(1, min(limit, len(tasks))))]
            # Results come with their futures, fetched in the client's event loop as tasks
            # end (one blocking round trip per result cost 17 ms of client CPU a task here).
            completed = as_completed(first, with_results=True, raise_errors=False)
            for future, result in completed:
                following = submit()
                if following is not None:
                    completed.add(following)
                index, name = futures.pop(future)
                if future.status != 'finished':
                    failures.append(RunFailure(name, _one_line(_task_error(result))))
                    bar.update(name, lambda: _running(client), failed=True)
                    continue
                future.release()
                bar.update(name, lambda: _running(client))
                on_result(index, result)
    finally:
        bar.close()
    if failures and raise_failures:
        raise RunFailures(failures)
    return failures


def _task_error(result):
    """Return the exception of a task that did not finish (as_completed's error result)."""
    if isinstance(result, BaseException):
        return result  # e.g. cancelled
    if isinstance(result, tuple) and len(result) == 3 and isinstance(result[1], BaseException):
        return result[1]  # (type, exception, traceback)
    return RuntimeError(f'task ended without a result ({result!r})')


def _one_line(exc):
    text = ' '.join(str(exc).split()) or type(exc).__name__
    name = type(exc).__name__
    if name == 'KilledWorker':
        return f'its worker died too often ({text})'
    return text if name in ('RunError', 'ValueError', 'BagError') else f'{name}: {text}'
