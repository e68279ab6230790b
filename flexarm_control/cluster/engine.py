"""
The cluster a command runs on: ``local[:N]`` or ``tcp://HOST:PORT``.

``local[:N]`` (the default) starts an embedded ``distributed.LocalCluster`` of ``N`` worker
processes (default: this machine's core count), one thread each (a run is single-threaded
Python; two threads would share one GIL), bound to 127.0.0.1, without the dashboard unless
asked; the workers fork from a server that imported what the runs need, once
(:func:`start_worker_server`). ``tcp://HOST:PORT`` connects to a running ``dask
scheduler`` whose ``dask worker`` processes may be on other machines (``docs/cluster.md``;
SLURM/PBS through dask-jobqueue, ``config/cluster/slurm_study.py``).
"""

import contextlib
import copy
import logging
import multiprocessing
import os
import re

__all__ = ['ClusterError', 'parse_cluster', 'open_client', 'local_cluster', 'batch_config',
           'start_worker_server', 'prepare_workers', 'DEFAULT_CLUSTER', 'WORKER_MODULES']

DEFAULT_CLUSTER = 'local'
#: The Dask settings of flexarm's local cluster (in ``config/cluster/``).
BATCH_CONFIG_FILE = 'dask-batch.yaml'
#: What every local worker imports before its first task: SIGINT ignored (the command
#: handles Ctrl-C, :mod:`.worker_process`), Dask's worker and a run's task (the plants, the
#: laws, the plain loop). The fork server imports them once.
WORKER_MODULES = ('flexarm_control.cluster.worker_process', 'distributed',
                  'flexarm_control.experiments.execution')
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


def start_method():
    """Return how local workers start: ``'forkserver'`` where the OS has it, else spawn."""
    return 'forkserver' if 'forkserver' in multiprocessing.get_all_start_methods() \
        else 'spawn'


def pre_spawn_environment():
    """
    Return the variables Dask's nanny sets before it spawns a worker, as strings.

    ``distributed.nanny.pre-spawn-environ`` (one OpenMP/BLAS thread, the malloc trim
    threshold), a variable this process has taking precedence, and the fixed hash seed the
    nanny gives when none is set. Read without importing ``distributed`` (which loads
    numpy, and so BLAS, 0.6 s): its defaults from its ``distributed.yaml``, anything a
    user configured from Dask's config.
    """
    import importlib.util
    import dask.config
    import yaml
    from flexarm_control.config_files import yaml_loader
    key = 'distributed.nanny.pre-spawn-environ'
    spec = importlib.util.find_spec('distributed')
    with open(os.path.join(os.path.dirname(spec.origin), 'distributed.yaml'),
              encoding='utf-8') as f:
        default = yaml.load(f, Loader=yaml_loader())['distributed']['nanny']['pre-spawn-environ']
    values = dask.config.get(key, default=default)
    environment = {name: os.environ.get(name, str(value)) for name, value in values.items()
                   if value is not None}
    if environment.get('PYTHONHASHSEED') in (None, '0'):
        environment['PYTHONHASHSEED'] = '6640'  # the nanny's choice (dask/distributed#8400)
    return environment


def start_worker_server(preload=()):
    """
    Start the fork server local workers are forked from, having imported ``preload``.

    Spawned workers each start a new interpreter and import Dask, numpy and flexarm
    again (0.5-0.8 s of CPU each on this project's machine, both at once on its two
    cores); forked from one server that imported them, they start with them, and close
    in 0.03 instead of 0.3 s (``docs/performance.md``). The server starts once per
    process: a later call's ``preload`` is not imported in it (a worker imports what it
    lacks). It returns at once; the server imports while the caller goes on. Without a
    fork server (not POSIX) it does nothing.

    Parameters
    ----------
    preload : iterable of str
        Modules beyond :data:`WORKER_MODULES` the tasks will import (a study's module,
        ``matplotlib.pyplot`` for its figures). One that raises ImportError there is
        skipped (a task that needs it imports it, and reports the error). The workers
        have the environment this process had when the server started.

    """
    if start_method() != 'forkserver':
        return
    from multiprocessing import forkserver
    # Forked, every worker has the server's environment: what a nanny sets before it
    # spawns one (one BLAS thread, the malloc trim, a fixed hash seed) is set for it.
    environment = pre_spawn_environment()
    # Before Dask's first get_mp_context() or after it: Dask then sets its own list (Dask
    # and its dependencies) for a server it would start, and this one is running.
    forkserver.set_forkserver_preload(list(dict.fromkeys(WORKER_MODULES + tuple(preload))))
    saved = {key: os.environ.get(key) for key in environment}
    os.environ.update(environment)
    try:
        forkserver.ensure_running()
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def prepare_workers(spec, preload=()):
    """
    Start a ``local[:N]`` spec's fork server now, importing ``preload`` while the caller goes on.

    A command calls it first thing, so the server's imports overlap its own (and Dask's
    scheduler start-up); :func:`open_client` later forks the workers from it. Any other
    spec (or a bad one, which :func:`open_client` reports) does nothing.
    """
    try:
        kind, _ = parse_cluster(spec)
    except ClusterError:
        return
    if kind == 'local':
        start_worker_server(preload)


def local_cluster(workers, batch=True, preload=()):
    """
    Start flexarm's ``LocalCluster``: ``workers`` processes of one thread, on 127.0.0.1.

    ``batch``: with the settings of :func:`batch_config` (False: Dask's defaults, which
    the dashboard's profile page needs). The workers are forked from the server of
    :func:`start_worker_server` (with ``preload``) where the OS has one. The caller closes
    it.
    """
    import dask
    from distributed import LocalCluster
    start_worker_server(preload)
    # The scheduler's HTTP endpoints (and, with bokeh installed, the dashboard) always on a
    # free loopback port: two clusters on one machine never compete for 8787. Only CRITICAL
    # worker logs: a worker whose heartbeat meets the scheduler closing at the end logs an
    # ERROR traceback; a task's own error comes back with its task (run_tasks reports it).
    settings = dict(batch_config() if batch else {})
    settings['distributed.worker.multiprocessing-method'] = start_method()
    with dask.config.set(settings):
        # The nannies get their own deep copy: they start every later worker (one that
        # was killed) with it, after this context has put Dask's values back into the
        # nested dicts a shallow copy would share.
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            host='127.0.0.1', dashboard_address='127.0.0.1:0',
                            silence_logs=logging.CRITICAL,
                            config=copy.deepcopy(dask.config.config))


@contextlib.contextmanager
def open_client(spec=DEFAULT_CLUSTER, dashboard=False, timeout=30.0, preload=()):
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
    preload : iterable of str
        Modules a local cluster's workers import before they start
        (:func:`start_worker_server`); a remote cluster's workers are as they are.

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
    cluster = local_cluster(value, batch=not dashboard, preload=preload)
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
