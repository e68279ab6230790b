"""
Fleet evaluation: every bag under a folder, one task each, one merged table.

``flexarm evaluate DIR --recursive [options]`` finds every bag under ``DIR`` (a folder with a
``metadata.yaml``, or a bare ``.mcap``/``.db3`` file elsewhere), evaluates each with the
same options as a single-bag evaluation, as a task on the cluster
(:mod:`flexarm_control.cluster`), and merges the results: one row per bag and signal, each
carrying the bag's path and the fields of a single-bag evaluation (``metrics.csv``). A bag
that cannot be evaluated (unreadable, a topic missing) is that bag's failure, reported in
one line with its reason; the others go on.
"""

import csv
import json
import os

from flexarm_control.cluster import run_tasks

__all__ = ['find_bags', 'evaluate_one', 'evaluate_fleet', 'fleet_rows', 'FIELDS',
           'format_fleet_table', 'write_fleet_csv', 'write_fleet_json',
           'write_fleet_markdown']

#: Columns of the merged table: the bag, then those of a single evaluation's metrics.csv.
FIELDS = ['bag', 'kind', 'name', 'unit', 'max', 'rms', 'ei', 'mean', 'std', 'samples',
          'value', 'cutoff_hz']
_BAG_FILES = ('.mcap', '.db3')


def find_bags(root):
    """
    Return every bag under ``root``, sorted.

    A folder holding ``metadata.yaml`` is one bag (not searched further); elsewhere every
    ``.mcap`` or ``.db3`` file is a bag of its own. Other files and folders are not bags.
    """
    bags = []
    for folder, dirs, files in os.walk(root):
        dirs.sort()
        if 'metadata.yaml' in files:
            bags.append(folder)
            dirs[:] = []
            continue
        bags += [os.path.join(folder, f) for f in sorted(files) if f.endswith(_BAG_FILES)]
    return sorted(bags)


def evaluate_one(bag, options, label):
    """
    Evaluate one bag (a task): return its results record (``results.json``'s content).

    Raises what :func:`~flexarm_control.evaluation.pipeline.evaluate_bag` raises; the fleet
    reports it as that bag's failure.
    """
    from flexarm_control.evaluation.pipeline import evaluate_bag
    from flexarm_control.evaluation.results import results_record
    evaluation = evaluate_bag(bag, **options)
    return results_record(evaluation.result, label, evaluation.settings, evaluation.notices)


def evaluate_fleet(root, options, cluster='local', progress=True):
    """
    Evaluate every bag under ``root`` as a cluster task.

    Parameters
    ----------
    root : str
        The folder searched (:func:`find_bags`).
    options : dict
        Keywords of :func:`~flexarm_control.evaluation.pipeline.evaluate_bag`, the same
        for every bag.
    cluster : str or distributed.Client
        Where the tasks run.
    progress : bool or callable(str) or None
        The progress bar, one line per bag, or nothing.

    Returns
    -------
    records : list of (str, dict)
        ``(bag path, results record)`` of each bag evaluated, in path order.
    failures : list of RunFailure
        ``name`` is the bag's path, ``error`` the reason in one line.

    """
    bags = find_bags(root)
    records = {}
    tasks = [(bag, evaluate_one, (bag, dict(options), os.path.relpath(bag, root)))
             for bag in bags]
    failures = run_tasks(tasks, lambda i, record: records.__setitem__(bags[i], record),
                         cluster=cluster, progress=progress, raise_failures=False,
                         label='bags')
    return [(bag, records[bag]) for bag in bags if bag in records], \
        sorted(failures, key=lambda f: f.name)


def fleet_rows(records):
    """Return the merged rows: one per bag and signal, then one per bag and chattering."""
    rows = []
    for bag, record in records:
        for name, stats in record['signals'].items():
            rows.append({'bag': bag, 'kind': 'error', 'name': name, 'value': '',
                         'cutoff_hz': '', **stats})
        chattering = record['chattering']
        for name, value in chattering['values'].items():
            rows.append({'bag': bag, 'kind': 'chattering', 'name': name,
                         'unit': chattering['unit'], 'value': value,
                         'cutoff_hz': chattering['cutoff_hz']})
    return [{key: row.get(key, '') for key in FIELDS} for row in rows]


def _cell(value):
    return f'{value:.5g}' if isinstance(value, float) else str(value)


def format_fleet_table(records):
    """Return the merged table as aligned text: bag, signal, unit, max, rms, e.i."""
    header = ('bag', 'signal', 'unit', 'max', 'rms', 'e.i.')
    rows = [(r['bag'], r['name'] if r['kind'] == 'error' else f'chattering {r["name"]}',
             r['unit'], _cell(r['max'] if r['kind'] == 'error' else r['value']),
             _cell(r['rms']), _cell(r['ei'])) for r in fleet_rows(records)]
    widths = [max(len(str(x[i])) for x in [header] + rows) for i in range(len(header))]
    lines = [' | '.join(c.ljust(w) if i < 3 else c.rjust(w)
                        for i, (c, w) in enumerate(zip(row, widths))).rstrip()
             for row in [header] + rows]
    lines.insert(1, '-+-'.join('-' * w for w in widths))
    return '\n'.join(lines)


def write_fleet_csv(records, path):
    """Write the merged rows as CSV (:data:`FIELDS`)."""
    with open(os.fspath(path), 'w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(fleet_rows(records))


def write_fleet_json(records, failures, path):
    """Write the merged rows, each bag's full record and the failures as one JSON file."""
    from flexarm_control.provenance import provenance
    document = {'format': 'flexarm-fleet-evaluation', 'rows': fleet_rows(records),
                'bags': [dict(record, bag=bag) for bag, record in records],
                'failures': [{'bag': f.name, 'error': f.error} for f in failures],
                'provenance': provenance()}
    with open(os.fspath(path), 'w', encoding='utf-8') as stream:
        json.dump(document, stream, indent=2, ensure_ascii=False)
        stream.write('\n')


def write_fleet_markdown(records, failures, path):
    """Write the merged table (every field) and the failures as Markdown."""
    lines = ['| ' + ' | '.join(FIELDS) + ' |', '|' + '---|' * len(FIELDS)]
    lines += ['| ' + ' | '.join(_cell(row[k]) for k in FIELDS) + ' |'
              for row in fleet_rows(records)]
    if failures:
        lines += ['', 'Bags that could not be evaluated:', '']
        lines += [f'- `{f.name}`: {f.error}' for f in failures]
    with open(os.fspath(path), 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines) + '\n')
