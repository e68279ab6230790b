"""
Benchmark: plain-loop and lockstep steps/s of the 6-joint arm next to the 2-joint rig.

Measured in the same run, taking turns (rig, arm, rig, arm, ...) so that a change of load
on this shared machine falls on both alike:

* plain loop: :func:`~flexarm_control.experiments.runner.run_plain_loop` of
  ``flywheel-pid-circle-coupled`` (2 joints, 4501 samples) and of ``arm6-pid-joint``
  (6 joints, MuJoCo RK4 x 4, 4001 samples); steps/s = samples / wall time of the loop
  (the reference is built and cached before the clock starts);
* lockstep: the same two experiments through the ROS nodes (simulator, one controller
  node per joint, recorder; ``--layout``, default ``shared``), steps/s as the simulator
  logs it (samples / wall time from its first to its last sample).

Prints each round and the median of the rounds, and the ratios arm6 / rig per round.

Usage: ``python benchmarks/arm6_throughput.py [--rounds 3] [--layout shared] [--json F]
[--keep]`` (``--keep``: keep each run's folder)
"""

import argparse
import statistics
import sys
import time

from _report import add_json_option, add_keep_option, print_table, run_folder, write_json

RIG = 'flywheel-pid-circle-coupled'
ARM = 'arm6-pid-joint'


def plain(name):
    """Return plain-loop steps/s of an experiment."""
    from flexarm_control.experiments import get_experiment
    from flexarm_control.experiments.runner import (
        reference_trajectory, run_plain_loop, sample_count)
    e = get_experiment(name)
    n = sample_count(e, reference_trajectory(e, 0.001), 0.001)  # builds (caches) the reference
    t0 = time.perf_counter()
    run_plain_loop(e)
    return n / (time.perf_counter() - t0)


def lockstep(name, layout, domain_id, keep=False):
    """Return the simulator's lockstep steps/s of an experiment through the nodes."""
    from flexarm_control.experiments import get_experiment
    from flexarm_control.experiments.ros_run import run_through_ros, simulator_summary
    with run_folder(f'flexarm-bench-{name}-', keep) as out:
        run_through_ros(get_experiment(name), out, domain_id=domain_id, verbose=False,
                        layout=layout, controller_state=False)
        return simulator_summary(out)['samples_per_s']


def _median(values):
    return statistics.median(values) if values else float('nan')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--layout', default='shared',
                        choices=('shared', 'controllers', 'isolated'))
    add_json_option(parser)
    add_keep_option(parser)
    args = parser.parse_args()
    from flexarm_control.experiments.domains import hold_domain_id
    domain = hold_domain_id()
    rates = {(mode, name): [] for mode in ('plain', 'lockstep') for name in (RIG, ARM)}
    for k in range(args.rounds):
        for name in (RIG, ARM):
            rates[('plain', name)].append(plain(name))
            rates[('lockstep', name)].append(lockstep(name, args.layout, domain, args.keep))
        print(f'round {k + 1}: ' + ', '.join(
            f'{mode} {name} {values[-1]:.0f}' for (mode, name), values in rates.items()),
            flush=True)
    results = {'layout': args.layout, 'rounds': args.rounds, 'steps_per_s': {
        f'{mode}:{name}': values for (mode, name), values in rates.items()}}
    rows = []
    for mode in ('plain', 'lockstep'):
        rig, arm = rates[(mode, RIG)], rates[(mode, ARM)]
        ratios = [a / r for a, r in zip(arm, rig)]
        results[f'ratio_{mode}'] = ratios
        label = mode if mode == 'plain' else f'lockstep ({args.layout})'
        rows.append((label, f'{_median(rig):,.0f}', f'{_median(arm):,.0f}',
                     ' / '.join(f'{x:.2f}' for x in ratios)))
    print()
    print_table(('mode', f'{RIG} (2 joints) steps/s', f'{ARM} (6 joints) steps/s',
                 'ratio arm6 / rig (per round)'), rows)
    write_json(args.json, results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
