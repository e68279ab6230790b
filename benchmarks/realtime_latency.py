"""
Benchmark: the 2-joint rig at 1 kHz on the wall clock, in each process layout.

The simulator steps on absolute deadlines of its own thread; each joint controller answers
every measurement it gets; the recorder keeps what it can (real-time QoS: nothing blocks).
From the simulator's end-of-run lines and its applied-command log this reports, per
layout:

* ``latency_p50_ms`` / ``latency_p99_ms``: measurement published to its command received;
* ``missed_fraction``: share of (sample, joint) pairs whose applied command was not the
  answer to the measurement it should have been (late or absent, zero effort by the
  watchdog included);
* ``samples`` and ``realtime_factor`` (simulated seconds / wall seconds);
* where the lateness came from: ``late_wakeups`` (the stepping thread woke > 0.1 period
  late), ``cpu_wait_ms`` (it was ready but not running: other threads on its CPU, what
  SCHED_FIFO removes, or a VM's idle vCPU waking) and ``steal_ms`` (CPU time the
  hypervisor took from this VM, all CPUs, ``/proc/stat`` in 10 ms steps: what nothing in
  the VM removes); null where not known.

The goals of issue 10 for the idle machine, shared layout, 60 s: p99 < 1 ms, missed < 0.1 %,
realtime_factor >= 0.999; each run states its layout.

Usage: ``python benchmarks/realtime_latency.py --seconds 60 [--layouts shared isolated]
[--json F] [--priority 0] [--process-priority 0] [--delay 0] [--keep]``

Each run's folder (bag, logs, applied-command log) is removed once read; ``--keep`` keeps
it, and its path is the run's ``output`` in the JSON (null otherwise).
"""

import argparse
import sys

from _report import add_json_option, add_keep_option, print_table, run_folder, write_json
import numpy as np

LAYOUTS = ('shared', 'controllers', 'isolated')


def run(layout, seconds, domain_id, priority, delay, process_priority=0, keep=False):
    """Run once; return the figures of one layout."""
    from flexarm_control.experiments import flywheel
    from flexarm_control.experiments.ros_run import (
        run_through_ros, SCHEDULE_FILE, simulator_summary)
    from flexarm_plants.nodes.plant_simulator import read_schedule
    # PID on the coupled circle, then holding its end: ``seconds`` of samples in all.
    e = flywheel.make_experiment('pid', 'circle', True, settle_time=max(seconds - 4.0, 0.5))
    with run_folder(f'flexarm-realtime-{layout}-', keep) as out:
        run_through_ros(e, out, domain_id=domain_id, verbose=False, mode='realtime',
                        layout=layout, controller_state=False, command_delay_samples=delay,
                        realtime_options={'realtime_priority': priority},
                        process_priority=process_priority)
        s = simulator_summary(out)
        _, answered, _ = read_schedule(f'{out}/logs/{SCHEDULE_FILE}')
    wanted = np.broadcast_to(np.arange(answered.shape[0])[:, None] - delay, answered.shape)
    due = wanted >= 0
    missed = (answered != wanted) & due
    return {'layout': layout, 'latency_p50_ms': s.get('latency_p50_ms'),
            'latency_p99_ms': s.get('latency_p99_ms'),
            'latency_max_ms': s.get('latency_max_ms'),
            'missed_fraction': float(missed.sum() / max(due.sum(), 1)),
            'samples': s['samples'], 'realtime_factor': s.get('realtime_factor'),
            'late_wakeups': s.get('late_wakeups'), 'cpu_wait_ms': s.get('cpu_wait_ms'),
            'steal_ms': s.get('steal_ms'),
            'command_delay_samples': delay,
            'realtime_priority': priority, 'process_priority': process_priority,
            'output': out if keep else None}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--layouts', nargs='+', default=['shared', 'isolated'],
                        choices=LAYOUTS)
    parser.add_argument('--priority', type=int, default=0,
                        help='SCHED_FIFO priority of the stepping thread (0: none)')
    parser.add_argument('--process-priority', type=int, default=0,
                        help='SCHED_FIFO priority of every node process but the '
                             "recorder's, set before they start (0: none)")
    parser.add_argument('--delay', type=int, default=0, help='command_delay_samples')
    add_json_option(parser)
    add_keep_option(parser)
    args = parser.parse_args()
    from flexarm_control.experiments.domains import hold_domain_id
    domain = hold_domain_id()
    results = []
    for layout in args.layouts:
        print(f'real time, layout {layout}, {args.seconds:.0f} s ...', flush=True)
        results.append(run(layout, args.seconds, domain, args.priority, args.delay,
                           args.process_priority, args.keep))
    print()
    print_table(('layout', 'samples', 'latency p50 / p99 / max (ms)', 'missed',
                 'realtime factor', 'late wake-ups', 'waited for a CPU', 'hypervisor steal'),
                ((r['layout'], r['samples'], f"{r['latency_p50_ms']:.3f} / "
                  f"{r['latency_p99_ms']:.3f} / {r['latency_max_ms']:.3f}",
                  f"{r['missed_fraction'] * 100:.3f} %", f"{r['realtime_factor']:.4f}",
                  r['late_wakeups'],
                  *('-' if r[k] is None else f'{r[k]:.0f} ms'
                    for k in ('cpu_wait_ms', 'steal_ms')))
                 for r in results))
    write_json(args.json, {'seconds': args.seconds, 'runs': results})
    return 0


if __name__ == '__main__':
    sys.exit(main())
