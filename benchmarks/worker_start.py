"""
Benchmark: a local cluster's start with workers forked from one server, against spawned ones.

Each round starts, in a new process each (so each pays its own imports, as a command does),
``open_client('local:2')`` with the modules a study's workers need, waits until both
workers have imported what a run and a figure use (a study's module, MuJoCo, pyplot), and
closes the cluster: once with the workers forked from the fork server
(``cluster.engine.start_worker_server``, the default where the OS has one) and once spawned
(``engine.start_method`` set to ``'spawn'`` in that process), alternately. For each:

* ``ready_s``: from the process's start to both workers ready;
* ``close_s``: the cluster's close;
* ``cpu_s``: the whole machine's CPU time (user + system, ``/proc/stat``) over the process,
  since the fork server is not a child that ``wait`` accounts for.

Prints every round, the medians and the ratios spawned / forked.

Usage: ``python benchmarks/worker_start.py [--rounds 3] [--study arm6] [--json F]``
"""

import argparse
import os
import statistics
import subprocess
import sys
import time

from _report import add_json_option, print_table, write_json


def _machine_cpu_s():
    with open('/proc/stat') as f:
        fields = f.readline().split()[1:]
    ticks = os.sysconf('SC_CLK_TCK')
    user, nice, system = (int(v) for v in fields[:3])
    return (user + nice + system) / ticks


def _ready_on_workers(names):
    """Import what a run and its figures need (a task); return the modules' count."""
    import importlib
    for name in names:
        importlib.import_module(name)
    return len(names)


def child(method, study):
    """Start, use and close a local:2 cluster; print ready_s and close_s."""
    t0 = time.monotonic()
    from flexarm_control.cluster import engine
    from flexarm_control.experiments import worker_modules
    if method == 'spawn':
        engine.start_method = lambda: 'spawn'
    names = worker_modules([study])
    engine.prepare_workers('local:2', names)
    with engine.open_client('local:2', preload=names) as client:
        futures = [client.submit(_ready_on_workers, names, pure=False, workers=[address])
                   for address in client.scheduler_info()['workers']]
        client.gather(futures)
        ready = time.monotonic() - t0
        t1 = time.monotonic()
    print(f'{ready:.4f} {time.monotonic() - t1:.4f}', flush=True)


def measure(method, study):
    """Return (ready_s, close_s, cpu_s) of one child process."""
    cpu0 = _machine_cpu_s()
    out = subprocess.run([sys.executable, __file__, '--child', method, '--study', study],
                         capture_output=True, text=True, check=True, timeout=300)
    cpu = _machine_cpu_s() - cpu0
    ready, close = (float(v) for v in out.stdout.split()[-2:])
    return ready, close, cpu


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--study', default='arm6')
    parser.add_argument('--child', choices=('forkserver', 'spawn'), help=argparse.SUPPRESS)
    add_json_option(parser)
    args = parser.parse_args()
    if args.child:
        child(args.child, args.study)
        return 0
    results = {'forkserver': [], 'spawn': []}
    rows = []
    for index in range(args.rounds):
        for method in ('spawn', 'forkserver'):
            ready, close, cpu = measure(method, args.study)
            results[method].append((ready, close, cpu))
            rows.append((index + 1, method, f'{ready:.2f}', f'{close:.2f}', f'{cpu:.2f}'))
    print_table(('round', 'workers', 'ready (s)', 'close (s)', 'machine CPU (s)'), rows)
    medians = {method: [statistics.median(v[i] for v in values) for i in range(3)]
               for method, values in results.items()}
    summary = {f'{method}_{key}': medians[method][i]
               for method in medians for i, key in enumerate(('ready_s', 'close_s', 'cpu_s'))}
    for i, key in enumerate(('ready_s', 'close_s', 'cpu_s')):
        summary[f'{key}_ratio_spawn_to_fork'] = medians['spawn'][i] / medians['forkserver'][i]
    print_table(('figure', 'value'), [(k, f'{v:.3f}') for k, v in summary.items()])
    if args.json:
        write_json(args.json, {'rounds': results, **summary})
    return 0


if __name__ == '__main__':
    sys.exit(main())
