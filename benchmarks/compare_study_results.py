"""
Compare two ``study.json`` files metric by metric, or two study folders file by file.

Usage::

    python benchmarks/compare_study_results.py REFERENCE.json NEW.json [--rtol 1e-12]
    python benchmarks/compare_study_results.py REFERENCE_DIR NEW_DIR [--rtol 0]

Two folders (``flexarm study NAME --output DIR``): their ``study.json`` as below, and
``runs.csv`` and ``study.md`` as text, equal but for the wall times (``N s wall`` and the
last cell of a run-time table row).

Every number of every run is compared (the ``wall_s`` and ``timing`` entries are skipped);
strings, booleans and nulls must be equal. Prints the number of values compared and the
largest relative difference, lists the first mismatches and exits 1 if any value differs
by more than ``rtol`` (relative, or absolute below 1e-300). The references of the three
studies (c9c2b9c, 2026-12-22) are in ``benchmarks/reference/``.
"""

import argparse
import json
import math
import os
import re
import sys

SKIPPED = {'wall_s', 'timing', 'provenance'}  # wall-clock figures and provenance: no metrics


def _walk(a, b, path, out):
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) - SKIPPED != set(b) - SKIPPED:
            out['mismatch'].append(f'{path}: keys {sorted(set(a) ^ set(b))}')
            return
        for key in a:
            if key not in SKIPPED:
                _walk(a[key], b[key], f'{path}.{key}', out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out['mismatch'].append(f'{path}: lengths {len(a)} and {len(b)}')
            return
        for i, (x, y) in enumerate(zip(a, b)):
            _walk(x, y, f'{path}[{i}]', out)
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)) \
            and not isinstance(a, bool) and not isinstance(b, bool):
        out['compared'] += 1
        if math.isnan(a) and math.isnan(b) or a == b:
            return
        scale = max(abs(a), abs(b))
        diff = abs(a - b) / scale if scale > 1e-300 else abs(a - b)
        out['max_rel'] = max(out['max_rel'], diff)
        if not diff <= out['rtol']:
            out['mismatch'].append(f'{path}: {a!r} != {b!r} (relative {diff:.3g})')
    elif a != b:
        out['mismatch'].append(f'{path}: {a!r} != {b!r}')


def compare(reference, new, rtol=1e-12):
    """Return ``{'compared', 'max_rel', 'mismatch': [...]}`` for two study documents."""
    out = {'compared': 0, 'max_rel': 0.0, 'mismatch': [], 'rtol': rtol}
    _walk(reference, new, 'study', out)
    return out


_WALL = (re.compile(r'\d+(\.\d+)? s wall'),
         re.compile(r'^(\| (plain loop|ROS lockstep) \|.*\| )[\d.]+( \|)$'))


def mask_wall_times(text):
    """Return ``text`` with its wall-clock figures replaced by ``W``."""
    lines = []
    for line in text.splitlines():
        line = _WALL[0].sub('W s wall', line)
        lines.append(_WALL[1].sub(r'\1W\3', line))
    return '\n'.join(lines)


def compare_folders(reference_dir, new_dir, rtol=0.0):
    """Compare two study folders; return ``(json comparison, [text mismatches])``."""
    docs = []
    for folder in (reference_dir, new_dir):
        with open(os.path.join(folder, 'study.json')) as f:
            docs.append(json.load(f))
    out = compare(docs[0], docs[1], rtol)
    texts = []
    for name, mask in (('runs.csv', lambda t: t), ('study.md', mask_wall_times)):
        pair = []
        for folder in (reference_dir, new_dir):
            with open(os.path.join(folder, name), encoding='utf-8') as f:
                pair.append(mask(f.read()))
        if pair[0] != pair[1]:
            a, b = (p.splitlines() for p in pair)
            first = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y),
                         min(len(a), len(b)))
            texts.append(f'{name}: differs from line {first + 1}')
    return out, texts


def main(argv=None):
    """Compare two study.json files; exit 1 on a difference beyond the tolerance."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('reference')
    parser.add_argument('new')
    parser.add_argument('--rtol', type=float, default=1e-12)
    args = parser.parse_args(argv)
    if os.path.isdir(args.reference) and os.path.isdir(args.new):
        try:
            out, texts = compare_folders(args.reference, args.new, args.rtol)
        except (OSError, ValueError) as exc:
            print(f'compare_study_results: {exc}', file=sys.stderr)
            return 2
        print(f'study.json: {out["compared"]} values compared, largest relative difference '
              f'{out["max_rel"]:.3g}, {len(out["mismatch"])} beyond {args.rtol:g}; '
              f'runs.csv and study.md: {"equal" if not texts else "; ".join(texts)}')
        for line in out['mismatch'][:20]:
            print('  ' + line)
        return 1 if out['mismatch'] or texts else 0
    try:
        with open(args.reference) as f:
            reference = json.load(f)
        with open(args.new) as f:
            new = json.load(f)
    except (OSError, ValueError) as exc:
        print(f'compare_study_results: {exc}', file=sys.stderr)
        return 2
    out = compare(reference, new, args.rtol)
    print(f'{out["compared"]} values compared, largest relative difference '
          f'{out["max_rel"]:.3g}, {len(out["mismatch"])} beyond {args.rtol:g}')
    for line in out['mismatch'][:20]:
        print('  ' + line)
    return 1 if out['mismatch'] else 0


if __name__ == '__main__':
    sys.exit(main())
