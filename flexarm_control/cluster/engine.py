"""
The cluster a command runs on: ``local[:N]`` or ``tcp://HOST:PORT``.

``local[:N]`` (the default) starts an embedded ``distributed.LocalCluster`` of ``N`` worker
processes (default: this machine's core count), one thread each (a run is single-threaded
Python; two threads would share one GIL), bound to 127.0.0.1, without the dashboard unless
asked. ``tcp://HOST:PORT`` connects to a running ``dask scheduler`` whose ``dask worker``
processes may be on other machines (``docs/cluster.md``; SLURM/PBS through dask-jobqueue,
``config/cluster/slurm_study.py``).
"""

import contextlib
import logging
import os
import re

__all__ = ['ClusterError', 'parse_cluster', 'open_client', 'DEFAULT_CLUSTER']

DEFAULT_CLUSTER = 'local'
_LOCAL = re.compile(r'^local(?::(\d+))?$')
_ADDRESS = re.compile(r'^(tcp|tls|inproc)://[^\s]+:\d+$')


class ClusterError(ValueError):
    """A cluster spec that cannot be used (the message says why)."""


def parse_cluster(spec):
    """
    Return ``('local', workers)`` or ``('address', address)`` for a ``--cluster`` value.

    Raises
    ------
    ClusterError
        On anything but ``local``, ``local:N`` (N >= 1) or ``tcp://HOST:PORT``.

    """
    spec = (spec or DEFAULT_CLUSTER).strip()
    match = _LOCAL.match(spec)
    if match:
        workers = int(match.group(1)) if match.group(1) else (os.cpu_count() or 1)
        if workers < 1:
            raise ClusterError(f'--cluster {spec}: the worker count must be >= 1')
        return 'local', workers
    if _ADDRESS.match(spec):
        return 'address', spec
    raise ClusterError(f'--cluster {spec!r}: give local, local:N or tcp://HOST:PORT '
                       '(a running dask scheduler)')


@contextlib.contextmanager
def open_client(spec=DEFAULT_CLUSTER, dashboard=False, timeout=30.0):
    """
    Yield a ``distributed.Client`` on the cluster ``spec`` names; close it afterwards.

    Parameters
    ----------
    spec : str or distributed.Client
        ``local``, ``local:N`` or ``tcp://HOST:PORT``; a Client is used as it is (and not
        closed).
    dashboard : bool
        Serve the local cluster's dashboard (on 127.0.0.1, a free port; its address is
        logged).
    timeout : float
        Seconds to wait for a remote scheduler.

    Raises
    ------
    ClusterError
        A bad spec, or a scheduler that does not answer.

    """
    from distributed import Client
    if isinstance(spec, Client):
        yield spec
        return
    kind, value = parse_cluster(spec)
    if kind == 'address':
        try:
            client = Client(value, timeout=timeout)
        except (OSError, TimeoutError) as exc:
            raise ClusterError(f'--cluster {value}: no dask scheduler answers ({exc})') \
                from None
        try:
            yield client
        finally:
            client.close()
        return
    from distributed import LocalCluster
    # The scheduler's HTTP endpoints (and, with bokeh installed, the dashboard) always on a
    # free loopback port: two clusters on one machine never compete for 8787. Only CRITICAL
    # worker logs: a worker whose heartbeat meets the scheduler closing at the end logs an
    # ERROR traceback; a task's own error comes back with its task (run_tasks reports it).
    cluster = LocalCluster(n_workers=value, threads_per_worker=1, processes=True,
                           host='127.0.0.1', dashboard_address='127.0.0.1:0',
                           silence_logs=logging.CRITICAL)
    client = Client(cluster)
    if dashboard:
        import importlib.util
        if importlib.util.find_spec('bokeh') is None:
            logging.getLogger(__name__).warning(
                'no dashboard: it needs bokeh (pip install "bokeh>=3.1")')
        else:
            logging.getLogger(__name__).warning('dashboard: %s', client.dashboard_link)
    try:
        yield client
    finally:
        client.close()
        cluster.close()
