"""
Speed of the signed path distance (the flywheel study's path error) against an earlier one.

Usage::

    python benchmarks/path_error_speed.py [--baseline-commit REV] [--repeat 7] [--json F]

The points and reference paths are those the evaluation of three flywheel-study runs in
the plain loop passes (SCARA tool points of the measured and the reference joint
positions). Both versions of ``flexarm_control/evaluation/path_error.py`` (this tree's and
the one at ``--baseline-commit``, read with ``git show``: the module imports numpy and
scipy only) are loaded into this one process and timed alternately, best of ``--repeat``; their
results must be equal bit for bit (the benchmark fails otherwise). Key: ``speedup`` (the
baseline's best time over this tree's, summed over the runs).
"""

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
TREE = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, TREE)

from _report import add_json_option, print_table, write_json  # noqa: E402

MODULE = 'flexarm_control/evaluation/path_error.py'
RUNS = ('flywheel-pid-linear-coupled', 'flywheel-dic-circle-coupled',
        'flywheel-tarokh-circle-uncoupled')
#: The last commit before the path-distance speed work.
BASELINE_COMMIT = '7ea9322'


def load_module(path, name):
    """Import the file at ``path`` as a module called ``name``."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def study_inputs():
    """Return [(run name, tool points, reference path)] as each run's evaluation has them."""
    from flexarm_control.evaluation import metrics
    from flexarm_control.experiments import flywheel
    from flexarm_control.experiments.runner import run_plain_loop
    seen = []
    real = metrics.signed_path_distance

    def capture(points, polyline, closed=None):
        seen.append((np.array(points), np.array(polyline)))
        return real(points, polyline, closed)
    out = []
    metrics.signed_path_distance = capture
    try:
        for name in RUNS:
            experiment = flywheel.get_experiment(name)
            flywheel.evaluate(experiment, run_plain_loop(experiment))
            out.append((name, *seen.pop()))
    finally:
        metrics.signed_path_distance = real
    return out


def best_time(function, points, path, repeat):
    """Return (best wall seconds, result) of ``repeat`` calls."""
    best, result = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = function(points, path)
        best = min(best, time.perf_counter() - t0)
    return best, result


def main(argv=None):
    """Time both versions on the study's inputs; print a table, optionally write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--baseline-commit', default=BASELINE_COMMIT)
    parser.add_argument('--repeat', type=int, default=7)
    add_json_option(parser)
    args = parser.parse_args(argv)
    source = subprocess.run(['git', 'show', f'{args.baseline_commit}:{MODULE}'], cwd=TREE,
                            capture_output=True, text=True)
    if source.returncode != 0:
        parser.error(f'cannot read {MODULE} at {args.baseline_commit}: '
                     f'{source.stderr.strip()}')
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, 'baseline_path_error.py')
        with open(path, 'w') as f:
            f.write(source.stdout)
        baseline = load_module(path, 'baseline_path_error')
    current = load_module(os.path.join(TREE, MODULE), 'current_path_error')
    rows, totals = [], {'baseline': 0.0, 'current': 0.0}
    for name, points, reference in study_inputs():
        times = {}
        for _ in range(2):  # alternately, so both see the same machine
            for label, module in (('baseline', baseline), ('current', current)):
                t, result = best_time(module.signed_path_distance, points, reference,
                                      max(1, args.repeat // 2))
                times[label] = min(times.get(label, np.inf), t)
                times[label + '_result'] = result
        if not np.array_equal(times['baseline_result'], times['current_result']):
            sys.exit(f'{name}: the two versions differ (max '
                     f'{np.abs(times["baseline_result"] - times["current_result"]).max()})')
        totals['baseline'] += times['baseline']
        totals['current'] += times['current']
        rows.append([name, str(len(points)), str(len(reference)),
                     f'{times["baseline"] * 1e3:.1f}', f'{times["current"] * 1e3:.1f}',
                     f'{times["baseline"] / times["current"]:.2f}'])
    speedup = totals['baseline'] / totals['current']
    print_table(['run', 'points', 'path vertices', f'{args.baseline_commit} ms', 'this tree ms',
                 'speedup'], rows)
    print(f'\nspeedup {speedup:.2f} (results equal bit for bit)')
    write_json(args.json, {'baseline_commit': args.baseline_commit,
                           'baseline_s': totals['baseline'], 'current_s': totals['current'],
                           'speedup': speedup, 'identical': True})


if __name__ == '__main__':
    main()
