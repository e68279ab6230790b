"""
Wall time of ``flexarm study STUDY --plain`` for this tree and a baseline tree, interleaved.

Usage::

    git archive 4042aab | tar -x -C /tmp/flexarm-before    # the tree before the speed work
    python benchmarks/plain_studies_wall_time.py --baseline-tree /tmp/flexarm-before \\
        [--studies cmm flexible-arm flywheel] [--repeat 2] [--json FILE]

Each round runs every study once with the baseline tree first on ``PYTHONPATH`` and once
with this tree, so both see the same machine load; the load average is printed with each
run (the machine is shared: read the figures of the quietest round). Every run's
``study.json`` is compared with ``benchmarks/reference/plain-<study>-study.json``
(:mod:`compare_study_results`): the count beyond 1e-12 is reported, and the run fails beyond
1e-8, a change of summation order (measured up to 9.1e-10 relative, on near-cancelling
contour means, when the CMM plant's products moved from BLAS to the C kernel's index order;
``test/data/study_sensitivity.json``). The references are the studies of c9c2b9c
(2026-12-22, this machine). The first ones, from before the plain-loop work, no longer
held: the flexible arm's metrics had moved since by 1e-5 to 4e-5 relative (its near-zero
means by up to 1.8; the commit that moved them was not traced), so every run of that study
failed the check.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
TREE = os.path.dirname(HERE)
sys.path.insert(0, HERE)

from _report import add_json_option, write_json  # noqa: E402
from compare_study_results import compare  # noqa: E402


def run_study(study, tree, output):
    """Run one plain study with ``tree`` first on the path; return wall seconds."""
    env = dict(os.environ)
    env['PYTHONPATH'] = tree + os.pathsep + env.get('PYTHONPATH', '')
    t0 = time.monotonic()
    subprocess.run([sys.executable, '-m', 'flexarm_control.cli', 'study', study, '--plain',
                    '--output', output], check=True, env=env, cwd=tree,
                   stdout=subprocess.DEVNULL)
    return time.monotonic() - t0


def main(argv=None):
    """Time the plain studies of both trees; print a table, optionally write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--baseline-tree', required=True,
                        help='source tree of the version to compare with')
    parser.add_argument('--studies', nargs='+', default=['cmm', 'flexible-arm', 'flywheel'])
    parser.add_argument('--repeat', type=int, default=1)
    add_json_option(parser)
    args = parser.parse_args(argv)
    if not os.path.isdir(os.path.join(args.baseline_tree, 'flexarm_control')):
        parser.error(f'{args.baseline_tree} has no flexarm_control package')
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for round_ in range(args.repeat):
            for study in args.studies:
                for label, tree in (('before', args.baseline_tree), ('after', TREE)):
                    out = os.path.join(tmp, f'{label}-{study}-{round_}')
                    load = os.getloadavg()[0]
                    wall = run_study(study, tree, out)
                    with open(os.path.join(out, 'study.json')) as f:
                        doc = json.load(f)
                    with open(os.path.join(HERE, 'reference',
                                           f'plain-{study}-study.json')) as f:
                        reference = json.load(f)
                    check = compare(reference, doc)
                    beyond = len(compare(reference, doc, rtol=1e-8)['mismatch'])
                    runs.append({'round': round_, 'study': study, 'tree': label,
                                 'wall_s': wall, 'load_before': load,
                                 'metrics_max_rel_diff': check['max_rel'],
                                 'metrics_beyond_1e-12': len(check['mismatch']),
                                 'metrics_beyond_1e-8': beyond})
                    print(f'round {round_} {study:<13} {label:<6} {wall:7.1f} s  '
                          f'(load {load:.2f}; metrics: max rel. diff '
                          f'{check["max_rel"]:.2g}, {len(check["mismatch"])} beyond 1e-12)',
                          flush=True)
    write_json(args.json, runs, announce=False)
    return 0 if all(r['metrics_beyond_1e-8'] == 0 for r in runs) else 1


if __name__ == '__main__':
    sys.exit(main())
