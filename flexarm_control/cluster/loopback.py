"""
A Dask scheduler and worker processes on 127.0.0.1, as they run on separate hosts.

``flexarm ... --cluster tcp://HOST:PORT`` talks to a scheduler someone started
(``dask scheduler``, ``dask worker ADDRESS``); :func:`scheduler_and_workers` starts the
same processes on this machine, bound to loopback, so a test or a benchmark exercises that
path without a second host.
"""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time

__all__ = ['scheduler_and_workers']


def _signal_group(proc, signum):
    # The process (and its group) may have ended since it was polled.
    try:
        os.killpg(proc.pid, signum)
    except ProcessLookupError:
        pass


def _written_address(scheduler_file):
    # The scheduler creates the file, then writes it: a file that exists may still be
    # empty or half written (seen under load), so it is read until it parses.
    try:
        with open(scheduler_file, encoding='utf-8') as f:
            return json.load(f)['address']
    except (OSError, ValueError, KeyError):
        return None


@contextlib.contextmanager
def scheduler_and_workers(folder, workers=2, pythonpath=(), timeout=60.0, batch=True):
    """
    Start ``dask scheduler`` and ``workers`` ``dask worker`` processes; stop them after.

    Parameters
    ----------
    folder : str or os.PathLike
        Where the scheduler writes its ``scheduler.json``.
    workers : int
        Worker processes, one thread each.
    pythonpath : sequence of str
        Folders put first on the processes' ``PYTHONPATH`` (modules the tasks need).
    timeout : float
        How long the scheduler may take to write its address, s.
    batch : bool
        Start them with ``config/cluster/dask-batch.yaml`` (``DASK_CONFIG``), as
        ``docs/cluster.md`` tells a lab to; False: Dask's defaults.

    Yields
    ------
    str
        The scheduler's ``tcp://127.0.0.1:PORT`` (the workers may still be connecting:
        ``Client.wait_for_workers``).

    """
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        list(pythonpath)
        + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    if batch:
        from flexarm_control.cluster.engine import batch_config_path
        env['DASK_CONFIG'] = os.path.dirname(batch_config_path())
    scheduler_file = os.path.join(os.fspath(folder), 'scheduler.json')
    quiet = {'env': env, 'stdout': subprocess.DEVNULL, 'stderr': subprocess.DEVNULL,
             'start_new_session': True}
    procs = [subprocess.Popen(
        [sys.executable, '-m', 'distributed.cli.dask_scheduler', '--host', '127.0.0.1',
         '--port', '0', '--no-dashboard', '--scheduler-file', scheduler_file], **quiet)]
    try:
        end = time.monotonic() + timeout
        address = None
        while address is None:
            if time.monotonic() > end or procs[0].poll() is not None:
                raise RuntimeError('the dask scheduler did not start')
            time.sleep(0.05)
            address = _written_address(scheduler_file)
        for _ in range(workers):
            procs.append(subprocess.Popen(
                [sys.executable, '-m', 'distributed.cli.dask_worker', address,
                 '--nthreads', '1', '--nworkers', '1', '--host', '127.0.0.1',
                 '--no-dashboard'], **quiet))
        yield address
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                _signal_group(proc, signal.SIGTERM)
        for proc in procs:
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                _signal_group(proc, signal.SIGKILL)
                proc.wait()
