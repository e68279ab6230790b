"""
Wall time of ``flexarm study STUDY --plain`` for this tree and a baseline tree, interleaved.

Usage::

    git archive 4042aab | tar -x -C /tmp/flexarm-before    # the tree before the speed work
    python benchmarks/plain_studies_wall_time.py --baseline-tree /tmp/flexarm-before \\
        [--studies cmm flexible-arm flywheel] [--repeat 2] [--no-together] [--json FILE]

Each round runs every study once with the baseline tree first on ``PYTHONPATH`` and once
with this tree, so both see the same machine load, then (unless ``--no-together``) all the
studies as one command of this tree, ``flexarm study A B C --plain``: one cluster, started
once. The load average is printed with each run (the machine is shared: read the figures
of the quietest round).

Numbers: every run of this tree must equal the baseline tree's run of the same round, and
the one command's each study its separate run, to 1e-8 relative (a change of summation
order moved near-cancelling contour means by up to 9.1e-10 when the CMM plant's products
moved from BLAS to the C kernel's index order, ``test/data/study_sensitivity.json``); the
script fails otherwise. Each run is also compared with
``benchmarks/reference/plain-<study>-study.json`` (:mod:`compare_study_results`), the
studies of c9c2b9c on the Intel machine of 2026-12-22, and that difference is reported, not
checked: on another CPU the Coulomb-friction arm's metrics move by up to 1e-5 relative
(its near-zero means by more; seen on an AMD EPYC, 2026-12-25), which the test suite's
stated tolerances allow (``test/test_study_numbers.py``).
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


def run_study(studies, tree, output):
    """Run plain studies (one command) with ``tree`` first on the path; return wall seconds."""
    env = dict(os.environ)
    env['PYTHONPATH'] = tree + os.pathsep + env.get('PYTHONPATH', '')
    t0 = time.monotonic()
    subprocess.run([sys.executable, '-m', 'flexarm_control.cli', 'study', *studies,
                    '--plain', '--output', output], check=True, env=env, cwd=tree,
                   stdout=subprocess.DEVNULL)
    return time.monotonic() - t0


def _document(folder):
    with open(os.path.join(folder, 'study.json')) as f:
        return json.load(f)


def _reference(study):
    with open(os.path.join(HERE, 'reference', f'plain-{study}-study.json')) as f:
        return json.load(f)


def main(argv=None):
    """Time the plain studies of both trees; print a table, optionally write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--baseline-tree', required=True,
                        help='source tree of the version to compare with')
    parser.add_argument('--studies', nargs='+', default=['cmm', 'flexible-arm', 'flywheel'])
    parser.add_argument('--repeat', type=int, default=1)
    parser.add_argument('--no-together', dest='together', action='store_false',
                        help='skip the one command running all the studies')
    add_json_option(parser)
    args = parser.parse_args(argv)
    if not os.path.isdir(os.path.join(args.baseline_tree, 'flexarm_control')):
        parser.error(f'{args.baseline_tree} has no flexarm_control package')
    runs, rounds, bad = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for round_ in range(args.repeat):
            docs, total = {}, {'before': 0.0, 'after': 0.0}
            for study in args.studies:
                for label, tree in (('before', args.baseline_tree), ('after', TREE)):
                    out = os.path.join(tmp, f'{label}-{study}-{round_}')
                    load = os.getloadavg()[0]
                    wall = run_study([study], tree, out)
                    total[label] += wall
                    docs[label, study] = doc = _document(out)
                    check = compare(_reference(study), doc)
                    runs.append({'round': round_, 'study': study, 'tree': label,
                                 'wall_s': wall, 'load_before': load,
                                 'reference_max_rel_diff': check['max_rel'],
                                 'reference_beyond_1e-12': len(check['mismatch'])})
                    print(f'round {round_} {study:<13} {label:<6} {wall:7.1f} s  '
                          f'(load {load:.2f}; against the reference: max rel. diff '
                          f'{check["max_rel"]:.2g}, {len(check["mismatch"])} beyond 1e-12)',
                          flush=True)
                same = compare(docs['before', study], docs['after', study], rtol=1e-8)
                bad += [f'round {round_} {study}: {m}' for m in same['mismatch']]
            summary = {'round': round_, 'separate_before_s': total['before'],
                       'separate_after_s': total['after']}
            if args.together:
                out = os.path.join(tmp, f'together-{round_}')
                load = os.getloadavg()[0]
                summary['together_after_s'] = wall = run_study(args.studies, TREE, out)
                for study in args.studies:
                    same = compare(docs['after', study],
                                   _document(os.path.join(out, study)), rtol=1e-8)
                    bad += [f'round {round_} together {study}: {m}'
                            for m in same['mismatch']]
                print(f'round {round_} one command, {len(args.studies)} studies, after '
                      f'{wall:7.1f} s  (load {load:.2f})', flush=True)
            rounds.append(summary)
            print(f'round {round_}: separate commands {total["before"]:.1f} s before, '
                  f'{total["after"]:.1f} s after' + (
                      f'; one command {summary["together_after_s"]:.1f} s'
                      if args.together else ''), flush=True)
    write_json(args.json, {'runs': runs, 'rounds': rounds, 'numbers_differ': bad},
               announce=False)
    for line in bad[:10]:
        print(f'numbers differ: {line}')
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
