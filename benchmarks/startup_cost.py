"""
Start-up cost of this tree against a baseline tree: node imports, `flexarm --help`, a ROS run.

Usage::

    git archive 30ccc09 | tar -x -C /tmp/flexarm-before
    cp flexarm_plants/_kernels*.so /tmp/flexarm-before/flexarm_plants/   # same plant backend
    python benchmarks/startup_cost.py --baseline-tree /tmp/flexarm-before \\
        [--experiment flywheel-pid-linear-2.5s-coupled] [--layouts shared isolated] \\
        [--repeat 3] [--json FILE]

Each measurement runs the baseline tree and this one back to back (first on
``PYTHONPATH``), ``--repeat`` times, interleaved, so both see the same machine load; the
best of the repeats is reported. Measured: the CPU time (user + system) and wall time of
a fresh interpreter importing each console script's module (what `ros2 run` starts), of
``flexarm --help``, and the wall time of one lockstep run through the nodes
(``flexarm run EXPERIMENT --layout L``: start-up, the run, the bag and the metrics).
"""

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
TREE = os.path.dirname(HERE)
sys.path.insert(0, HERE)

from _report import add_json_option, print_table, write_json  # noqa: E402


def console_modules(tree):
    """The console scripts' modules of ``tree``'s setup.py."""
    with open(os.path.join(tree, 'setup.py'), encoding='utf-8') as f:
        lines = [line.strip().strip("',") for line in f if ' = flexarm' in line]
    return sorted({line.split('=')[1].strip().split(':')[0] for line in lines})


def timed(argv, tree, cwd):
    """Run ``argv`` with ``tree`` first on the path; return (wall s, child CPU s)."""
    env = dict(os.environ)
    env['PYTHONPATH'] = tree + os.pathsep + env.get('PYTHONPATH', '')
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    subprocess.run(argv, check=True, env=env, cwd=cwd, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv=None):
    """Measure both trees; print a table, optionally write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--baseline-tree', required=True,
                        help='source tree of the version to compare with')
    parser.add_argument('--experiment', default='flywheel-pid-linear-2.5s-coupled')
    parser.add_argument('--layouts', nargs='+', default=['shared', 'isolated'])
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--domain-id', type=int, default=97)
    add_json_option(parser)
    args = parser.parse_args(argv)
    if not os.path.isdir(os.path.join(args.baseline_tree, 'flexarm_control')):
        parser.error(f'{args.baseline_tree} has no flexarm_control package')
    trees = (('before', os.path.abspath(args.baseline_tree)), ('after', TREE))
    cases = [(f'import {m}', [sys.executable, '-c', f'import {m}'])
             for m in console_modules(TREE)]
    cases.append(('flexarm --help', [sys.executable, '-m', 'flexarm_control.cli', '--help']))
    best = {}
    with tempfile.TemporaryDirectory() as tmp:
        for layout in args.layouts:
            out = os.path.join(tmp, 'run')
            cases.append((f'flexarm run {args.experiment} --layout {layout}',
                          [sys.executable, '-m', 'flexarm_control.cli', 'run',
                           args.experiment, '--layout', layout, '--output', out,
                           '--overwrite', '--domain-id', str(args.domain_id)]))
        for round_ in range(args.repeat):
            for name, command in cases:
                for label, tree in trees:
                    wall, cpu = timed(command, tree, tree)
                    old = best.get((name, label))
                    if old is None or wall < old[0]:
                        best[(name, label)] = (wall, cpu)
            print(f'round {round_ + 1} of {args.repeat} done', file=sys.stderr, flush=True)
    rows, results = [], []
    for name, _ in cases:
        (bw, bc), (aw, ac) = best[(name, 'before')], best[(name, 'after')]
        rows.append([name, f'{bw:.2f} / {bc:.2f}', f'{aw:.2f} / {ac:.2f}', f'{bw / aw:.2f}'])
        results.append({'case': name, 'before_wall_s': bw, 'before_cpu_s': bc,
                        'after_wall_s': aw, 'after_cpu_s': ac, 'wall_ratio': bw / aw})
    print_table(['case (best of %d)' % args.repeat, 'before wall / CPU s',
                 'after wall / CPU s', 'before / after (wall)'], rows)
    write_json(args.json, {'repeat': args.repeat, 'experiment': args.experiment,
                           'cases': results, 'load_after': os.getloadavg()[0]})
    return 0


if __name__ == '__main__':
    sys.exit(main())
