"""
Plain-loop throughput per plant, next to baselines measured in the same run.

For one representative experiment of each study it times, interleaved and repeated
(best of ``--repeat``, CPU time of this process so that other load on the machine counts
less):

* ``loop``: :func:`flexarm_control.experiments.runner.run_plain_loop` (the optimised loop);
* ``reference_loop``: the pre-optimisation loop and plant models, from git history at
  ``benchmarks/_baseline.BASELINE_COMMIT`` (checked out into a temporary worktree and run in
  a child process; its CPU time is measured there; its samples are checked equal). Without
  git history it says so and runs the current loop only (the reference figures are then
  null in the JSON);
* ``plant_only``: the plant alone, stepped with the loop's recorded applied efforts
  (``sense``/``true_values``/``step``: the part no loop can remove).

and prints samples/s of each and the speed-up ``loop / reference_loop``::

    python benchmarks/plain_loop_throughput.py [--repeat 3] [--json FILE]
"""

import argparse
import contextlib
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _baseline import (  # noqa: E402
    BASELINE_COMMIT, baseline_tree, BaselineProcess, BaselineUnavailable)
from _report import add_json_option, write_json  # noqa: E402
from flexarm_control.experiments import get_experiment, runner  # noqa: E402

EXPERIMENTS = {
    'flywheel_rig': 'flywheel-pid-circle-coupled',
    'flexible_arm': 'arm-gpi-omega1x-coulomb',
    'cmm': 'cmm-flexible-ptc-37.5',
}
FIELDS = ('position', 'velocity', 'effort', 'command', 'true_position', 'true_velocity',
          'true_effort')


def _cpu(fn):
    t0 = time.process_time()
    out = fn()
    return time.process_time() - t0, out


def plant_only(experiment, efforts):
    """Step the experiment's plant alone with ``efforts`` (n, joints): CPU s."""
    parameters = runner.resolved_parameters(experiment)[runner.SIMULATOR_NODE]
    probe, ts = runner.build_plant(parameters)
    trajectory = runner.reference_trajectory(experiment, ts)
    plant, _ = runner.build_plant(
        parameters, runner.initial_position(experiment, trajectory, probe.joint_names))
    rows = efforts.tolist()
    t0 = time.process_time()
    for u in rows:
        plant.sense()
        plant.true_values()
        plant.step(u)
    return time.process_time() - t0


def measure(name, repeat, baseline=None):
    """Return the figures of one plant's experiment (``baseline``: a BaselineProcess)."""
    experiment = get_experiment(EXPERIMENTS[name])
    best = {'loop': np.inf, 'reference_loop': np.inf, 'plant_only': np.inf}
    for _ in range(repeat):
        t, new = _cpu(lambda: runner.run_plain_loop(experiment))
        best['loop'] = min(best['loop'], t)
        if baseline is not None:
            old = baseline.loop(experiment.name)
            best['reference_loop'] = min(best['reference_loop'], old['cpu_s'])
        best['plant_only'] = min(best['plant_only'],
                                 plant_only(experiment, new.applied_command))
    if baseline is not None:
        for field in FIELDS:
            if not np.array_equal(getattr(new, field), old[field], equal_nan=True):
                raise SystemExit(f'{name}: the loop and the reference differ in {field}')
    samples = new.samples
    out = {'experiment': experiment.name, 'samples': samples}
    for key, seconds in best.items():
        measured = math.isfinite(seconds)
        out[f'{key}_samples_per_s'] = samples / seconds if measured else None
        out[f'{key}_us_per_sample'] = 1e6 * seconds / samples if measured else None
    out['speedup_vs_reference'] = (best['reference_loop'] / best['loop']
                                   if baseline is not None else None)
    return out


def _figure(value, unit=''):
    return f'{value:.0f}{unit}' if value is not None else '-'


def main(argv=None):
    """Print (and optionally write as JSON) the throughput of each plant's plain loop."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--repeat', type=int, default=3, help='runs of each, best kept')
    add_json_option(parser)
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error('--repeat must be >= 1')
    results = {}
    with contextlib.ExitStack() as stack:
        try:
            baseline = stack.enter_context(
                BaselineProcess(stack.enter_context(baseline_tree())))
            print(f'reference: the loop and plants of commit {BASELINE_COMMIT[:12]} '
                  '(git worktree, child process)')
        except BaselineUnavailable as exc:
            baseline = None
            print(f'no reference: {exc}; the current loop only')
        print(f'{"plant":<14} {"experiment":<30} {"loop":>10} {"reference":>10} '
              f'{"plant only":>10} {"speed-up":>9}   (samples/s, CPU time, best of '
              f'{args.repeat})')
        for name in EXPERIMENTS:
            r = measure(name, args.repeat, baseline)
            results[name] = r
            speedup = r['speedup_vs_reference']
            print(f'{name:<14} {r["experiment"]:<30} {_figure(r["loop_samples_per_s"]):>10} '
                  f'{_figure(r["reference_loop_samples_per_s"]):>10} '
                  f'{_figure(r["plant_only_samples_per_s"]):>10} '
                  + (f'{speedup:>8.2f}x' if speedup is not None else f'{"-":>9}'))
    results['load_average'] = os.getloadavg()
    write_json(args.json, results, announce=False)
    return 0


if __name__ == '__main__':
    sys.exit(main())
