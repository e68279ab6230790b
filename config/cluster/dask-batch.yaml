# Dask settings for workers that only run flexarm's batch tasks (studies, sweeps, tuning,
# fleet evaluation). flexarm's own local cluster (--cluster local[:N]) starts with them;
# for a lab's `dask scheduler` / `dask worker` processes, point Dask at this folder:
#   DASK_CONFIG=/path/to/flexarm/config/cluster dask worker tcp://HOST:8786 --nthreads 1
# Why: a worker's statistical profiler samples the task's stack every 10 ms (it feeds the
# dashboard's profile page) and its event-loop watchdog, memory and system monitors wake it
# every 20, 100 and 500 ms; on a machine whose cores all run tasks, that time is taken
# from the tasks (docs/cluster.md). With the dashboard asked for (--dashboard), flexarm's
# local cluster keeps Dask's defaults.
distributed:
  worker:
    profile:
      enabled: false
    memory:
      monitor-interval: 1s
  admin:
    tick:
      interval: 1s
    system-monitor:
      interval: 2s
