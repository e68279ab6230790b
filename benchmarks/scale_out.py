"""
Benchmark: a 64-run plain-loop sweep serially, on ``local:2`` and on a separate cluster.

Measured in one run, on one machine (this machine's two cores):

* ``serial_s``: the 64 runs one after the other in this process (the baseline);
* ``local_s``: the same runs as tasks on flexarm's ``local:2`` (an embedded
  ``LocalCluster`` with ``config/cluster/dask-batch.yaml``'s settings);
* ``local_dask_defaults_s``: the same on a ``LocalCluster`` with Dask's default settings
  (started for its turn only), and ``batch_config_speedup`` = its time / ``local_s``;
* ``cluster_s``: the same runs on a ``dask scheduler`` with two ``dask worker`` processes
  started separately on 127.0.0.1, as two machines would be (with the batch settings,
  through ``DASK_CONFIG``, as ``docs/cluster.md`` tells a lab to start them);
* ``startup_s``: the cluster start-up (the slower of the two; workers up and their
  imports done), timed apart and not in the others;
* ``speedup`` = serial_s / min(local_s, cluster_s), ``efficiency`` = speedup / 2;
* ``two_processes_s``: the machine's own ceiling, no Dask: the runs split in two halves
  (alternate runs) over two plain worker processes started and warmed beforehand;
  ``machine_efficiency`` = serial_s / (2 * two_processes_s) is what two cores of this
  machine give two CPU-bound processes (a VM's two vCPUs need not be two whole cores),
  ``dask_overhead`` = min(local_s, cluster_s) / two_processes_s what Dask adds to it;
* ``efficiency_per_repeat``: serial_s / (2 * min(local_s, cluster_s)) of each repeat, its
  runs minutes apart at most (the best times of different repeats may come from different
  phases of the VM's drift), and ``efficiency_median``, their median;
* ``identical``: every number of every run (positions, commands, metrics) equal to the
  serial run's, in both clusters. As in ``flexarm sweep``, a task sends back only what
  the client needs: here the run's numbers, taken in the worker (as the two plain
  processes do), not its whole recording;
* ``kill_s`` / ``kill_identical``: ``local:2`` again with one worker SIGKILLed while it
  runs a task (the nanny restarts it, the scheduler reruns the task).

Each time is the best of ``--repeats`` (default 3) interleaved repeats: this VM's speed
drifts within minutes, and interleaving gives each mode the same drift.

Usage: ``python benchmarks/scale_out.py [--repeats 3] [--runs 64] [--json F]``
"""

import argparse
import contextlib
import dataclasses
import json
import os
import signal
import statistics
import sys
import tempfile
import time

import numpy as np


def sweep(runs):
    """Return ``runs`` short flywheel runs: 4 laws x spring on/off x durations."""
    from flexarm_control.experiments import flywheel
    out = []
    laws = ('pid', 'tarokh', 'dic', 'ddic')
    per = max(1, runs // (2 * len(laws)))
    for law in laws:
        for coupled in (True, False):
            base = flywheel.make_experiment(law, 'circle', coupled, settle_time=0.0)
            for i in range(per):
                out.append(dataclasses.replace(base, name=f'{base.name}-{i}',
                                               stop_after=0.6 + 0.05 * i))
    return out[:runs]


def evaluate(experiment, recording):
    """Metrics of one run (run in the worker)."""
    from flexarm_control.experiments import flywheel
    return flywheel.evaluate(experiment, recording)


def fingerprint(recording, evaluation):
    """Every number of a run, for the identity check."""
    numbers = [recording.position.ravel(), recording.command.ravel()]
    for stats in evaluation.signals.values():
        numbers.append(np.array([stats.max, stats.rms, stats.ei, stats.mean, stats.std]))
    return np.concatenate(numbers)


def fingerprint_in_worker(experiment, recording):
    """Return the run's fingerprint, computed where it ran (only it travels to the client)."""
    return fingerprint(recording, evaluate(experiment, recording))


def run_in_turn(experiments):
    """Run the experiments one after the other here; return their fingerprints."""
    from flexarm_control.experiments.runner import run_plain_loop
    return {e.name: fingerprint(r, evaluate(e, r))
            for e, r in ((e, run_plain_loop(e)) for e in experiments)}


def run_serial(experiments):
    t0 = time.monotonic()
    out = run_in_turn(experiments)
    return time.monotonic() - t0, out


def _import_runner():
    # Imports happen once per process: start-up, not sweep time. One short run and its
    # evaluation load all of them (scipy.signal alone takes ~2 s, in the evaluation).
    from flexarm_control.experiments.runner import run_plain_loop
    e = dataclasses.replace(sweep(1)[0], stop_after=0.05)
    fingerprint_in_worker(e, run_plain_loop(e))


def start_two_processes():
    """Two plain worker processes (no Dask), their imports done: the machine's ceiling."""
    import concurrent.futures
    import multiprocessing
    pool = concurrent.futures.ProcessPoolExecutor(
        2, mp_context=multiprocessing.get_context('spawn'))
    # Two tasks at once, so that each process starts and imports.
    for warming in [pool.submit(_import_runner) for _ in range(2)]:
        warming.result()
    return pool


def run_two_processes(pool, experiments):
    t0 = time.monotonic()
    halves = [pool.submit(run_in_turn, experiments[i::2]) for i in range(2)]
    out = {}
    for half in halves:
        out.update(half.result())
    return time.monotonic() - t0, out


def run_on(where, experiments, kill=False):
    """Run on a cluster (one client at a time in this process: two confuse its loop)."""
    from distributed import Client
    with Client(where) as client:
        client.wait_for_workers(2)
        return _run_on(client, experiments, kill)


def _run_on(client, experiments, kill):
    from flexarm_control.experiments.execution import run_many
    out, killed = {}, []

    def on_result(e, recording, numbers):
        out[e.name] = numbers
        if kill and not killed:
            busy = [w for w, keys in client.processing().items() if keys]
            if busy:
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
    t0 = time.monotonic()
    run_many(experiments, on_result, through_ros=False, cluster=client, progress=None,
             evaluate=fingerprint_in_worker, keep_recording=False)
    return time.monotonic() - t0, out, bool(killed)


def _warm(client):
    client.run(_import_runner)


def start_local(batch=True):
    """flexarm's local cluster of 2 workers (``batch=False``: with Dask's defaults)."""
    from distributed import Client
    from flexarm_control.cluster.engine import local_cluster
    t0 = time.monotonic()
    cluster = local_cluster(2, batch=batch)
    with Client(cluster) as client:
        client.wait_for_workers(2)
        _warm(client)
    return cluster, time.monotonic() - t0


def start_separate(stack, folder):
    """A scheduler and two worker processes on loopback (closed with ``stack``)."""
    from distributed import Client
    from flexarm_control.cluster.loopback import scheduler_and_workers
    t0 = time.monotonic()
    address = stack.enter_context(scheduler_and_workers(
        folder, workers=2, pythonpath=[os.path.dirname(os.path.abspath(__file__))]))
    with Client(address) as client:
        client.wait_for_workers(2)
        _warm(client)
    return address, time.monotonic() - t0


def same(a, b):
    return set(a) == set(b) and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def main(argv=None):
    """Measure and print the table; ``--json F`` writes the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--runs', type=int, default=64)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--json', help='write the figures to this file')
    args = parser.parse_args(argv)
    experiments = sweep(args.runs)
    _import_runner()  # this process's imports, before the serial run is timed
    times = {'serial': [], 'two_processes': [], 'local': [], 'local_dask_defaults': [],
             'cluster': [], 'kill': []}
    identical = kill_identical = True
    killed_any = False
    with tempfile.TemporaryDirectory() as folder, contextlib.ExitStack() as stack:
        local_cluster, local_startup = start_local()
        stack.callback(local_cluster.close)
        address, separate_startup = start_separate(stack, folder)
        pool = start_two_processes()
        stack.callback(pool.shutdown)
        for repeat in range(args.repeats):
            serial_s, reference = run_serial(experiments)
            two_s, got = run_two_processes(pool, experiments)
            identical &= same(got, reference)
            local_s, got, _ = run_on(local_cluster, experiments)
            identical &= same(got, reference)
            # The baseline of the batch settings: started for its turn only (idle, Dask's
            # defaults keep a 2-worker cluster busy ~7 % of a core), start-up not timed.
            defaults_cluster, _ = start_local(batch=False)
            try:
                defaults_s, got, _ = run_on(defaults_cluster, experiments)
            finally:
                defaults_cluster.close()
            identical &= same(got, reference)
            cluster_s, got, _ = run_on(address, experiments)
            identical &= same(got, reference)
            kill_s, got, killed = run_on(local_cluster, experiments, kill=True)
            kill_identical &= same(got, reference)
            killed_any |= killed
            for key, value in (('serial', serial_s), ('two_processes', two_s),
                               ('local', local_s), ('local_dask_defaults', defaults_s),
                               ('cluster', cluster_s), ('kill', kill_s)):
                times[key].append(value)
            print(f'repeat {repeat}: serial {serial_s:.2f} s, two plain processes '
                  f'{two_s:.2f} s, local:2 {local_s:.2f} s (Dask defaults {defaults_s:.2f} s), '
                  f'scheduler+2 workers {cluster_s:.2f} s, one worker killed '
                  f'{kill_s:.2f} s', flush=True)
    best = {k: min(v) for k, v in times.items()}
    per_repeat = [s / (2.0 * min(a, b))
                  for s, a, b in zip(times['serial'], times['local'], times['cluster'])]
    speedup = best['serial'] / min(best['local'], best['cluster'])
    figures = {'runs': len(experiments), 'repeats': args.repeats,
               'serial_s': best['serial'], 'local_s': best['local'],
               'cluster_s': best['cluster'], 'startup_s': max(local_startup, separate_startup),
               'speedup': speedup, 'efficiency': speedup / 2.0, 'identical': bool(identical),
               'kill_s': best['kill'], 'kill_identical': bool(kill_identical and killed_any),
               'efficiency_per_repeat': per_repeat,
               'efficiency_median': statistics.median(per_repeat),
               'two_processes_s': best['two_processes'],
               'machine_efficiency': best['serial'] / (2.0 * best['two_processes']),
               'dask_overhead': min(best['local'], best['cluster']) / best['two_processes'],
               'local_dask_defaults_s': best['local_dask_defaults'],
               'batch_config_speedup': best['local_dask_defaults'] / best['local'],
               'all_s': times}
    for key in ('serial_s', 'two_processes_s', 'local_s', 'local_dask_defaults_s', 'cluster_s',
                'startup_s', 'kill_s'):
        print(f'{key:>15}: {figures[key]:8.2f}')
    print(f'        speedup: {speedup:8.2f}  (efficiency {speedup / 2:.2f} on 2 workers; '
          f'two plain processes: {figures["machine_efficiency"]:.2f}; Dask '
          f'{figures["dask_overhead"]:.3f}x their time)')
    print(f'  flexarm\'s batch settings (config/cluster/dask-batch.yaml): local:2 '
          f'{figures["batch_config_speedup"]:.3f}x faster than with Dask\'s defaults')
    print(f'  per repeat: efficiency {", ".join(f"{e:.2f}" for e in per_repeat)} '
          f'(median {statistics.median(per_repeat):.2f})')
    print(f' identical: {identical}; with a worker killed: {figures["kill_identical"]}')
    if args.json:
        from flexarm_control.provenance import provenance
        with open(args.json, 'w') as f:
            json.dump({**figures, 'provenance': provenance()}, f, indent=2)
        print(f'written to {args.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
