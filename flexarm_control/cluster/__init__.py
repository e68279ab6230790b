"""
Runs as Dask tasks: on this machine's cores or on a lab's cluster.

Every study, sweep, tuning search and fleet evaluation executes its runs here, one task a
run, on a ``dask.distributed`` cluster (:mod:`.engine`: ``local[:N]``, an embedded
``LocalCluster`` bound to 127.0.0.1, or ``tcp://HOST:PORT``, a running scheduler).
:func:`.execution.run_tasks` submits tasks, hands each result back as it completes,
reports failures without stopping the rest, and shows one progress bar over the tasks.
What a run's task is lives with the runs (:mod:`flexarm_control.experiments.execution`).
"""

from .engine import ClusterError, open_client, parse_cluster
from .execution import RunFailure, RunFailures, run_tasks

__all__ = ['ClusterError', 'open_client', 'parse_cluster', 'run_tasks', 'RunFailure',
           'RunFailures']
