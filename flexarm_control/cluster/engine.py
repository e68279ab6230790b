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
import copy
import logging
import os
import re

__all__ = ['ClusterError', 'parse_cluster', 'open_client', 'local_cluster', 'batch_config',
           'DEFAULT_CLUSTER']

DEFAULT_CLUSTER = 'local'
#: The Dask settings of flexarm's local cluster (in ``config/cluster/``).
BATCH_CONFIG_FILE = 'dask-batch.yaml'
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


def batch_config_path():
    """Return the path of ``config/cluster/dask-batch.yaml`` (source tree or installed)."""
    from flexarm_control.config_files import config_path
    return config_path(os.path.join('cluster', BATCH_CONFIG_FILE))


def batch_config():
    """
    Return the Dask settings of a batch worker, as dotted keys (``dask.config.set``).

    They are ``config/cluster/dask-batch.yaml``'s (the file a lab's workers load through
    ``DASK_CONFIG``): the workers' statistical profiler off, the event-loop watchdog and
    the memory and system monitors at 1-2 s instead of 20-500 ms (``docs/cluster.md``).
    """
    import yaml
    with open(batch_config_path()) as f:
        tree = yaml.safe_load(f)
    flat = {}

    def walk(prefix, node):
        for key, value in node.items():
            if isinstance(value, dict):
                walk(f'{prefix}{key}.', value)
            else:
                flat[f'{prefix}{key}'] = value
    walk('', tree)
    return flat


def local_cluster(workers, batch=True):
    """
    Start flexarm's ``LocalCluster``: ``workers`` processes of one thread, on 127.0.0.1.

    ``batch``: with the settings of :func:`batch_config` (False: Dask's defaults, which
    the dashboard's profile page needs). The caller closes it.
    """
    import dask
    from distributed import LocalCluster
    # The scheduler's HTTP endpoints (and, with bokeh installed, the dashboard) always on a
    # free loopback port: two clusters on one machine never compete for 8787. Only CRITICAL
    # worker logs: a worker whose heartbeat meets the scheduler closing at the end logs an
    # ERROR traceback; a task's own error comes back with its task (run_tasks reports it).
    with dask.config.set(batch_config() if batch else {}):
        # The nannies get their own deep copy: they start every later worker (one that
        # was killed) with it, after this context has put Dask's values back into the
        # nested dicts a shallow copy would share.
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            host='127.0.0.1', dashboard_address='127.0.0.1:0',
                            silence_logs=logging.CRITICAL,
                            config=copy.deepcopy(dask.config.config))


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
    cluster = local_cluster(value, batch=not dashboard)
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
