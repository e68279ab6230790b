"""
Results files: save the metrics of one run, merge many runs into one comparison table.

Like evo's ``--save_results`` / ``evo_res``: ``flexarm evaluate ... --save-results run.json``
writes one self-describing JSON file per run (label, settings, notices, every statistic of
every signal, the chattering index); ``flexarm results a.json b.json ...`` lines them up,
one row per run and one column per signal, for each chosen metric.

File layout (``format`` = ``flexarm-evaluation-results``, ``format_version`` = 1)::

    {"format": ..., "format_version": 1, "label": "run A", "created": "2026-...Z",
     "settings": {...}, "notices": [...],
     "signals": {"joint1": {"max", "rms", "ei", "mean", "std", "unit", "samples"}, ...},
     "chattering": {"unit": "N·m", "cutoff_hz": 20.0, "values": {"joint1": 0.01, ...}}}
"""

import csv
import datetime
import json
import os

from flexarm_control.provenance import provenance

__all__ = ['RESULTS_FORMAT', 'RESULTS_FORMAT_VERSION', 'METRICS', 'results_record',
           'save_results', 'load_results', 'comparison', 'format_comparison',
           'write_comparison_csv', 'write_comparison_markdown', 'write_comparison_json']

RESULTS_FORMAT = 'flexarm-evaluation-results'
RESULTS_FORMAT_VERSION = 1
#: Metrics a comparison table can show; ``chattering`` is the chattering index per joint.
METRICS = ('max', 'rms', 'ei', 'mean', 'std', 'samples', 'chattering')


def results_record(result, label, settings=None, notices=()):
    """
    Return the results-file content of one run.

    Parameters
    ----------
    result : EvaluationResult
        The metrics of the run.
    label : str
        Name of the run in comparison tables.
    settings : dict, optional
        JSON-serialisable description of what was compared and how.
    notices : sequence of str, optional
        Notices the evaluation gave.

    Returns
    -------
    dict

    """
    return {
        'format': RESULTS_FORMAT,
        'format_version': RESULTS_FORMAT_VERSION,
        'label': str(label),
        'created': datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%dT%H:%M:%SZ'),
        'settings': dict(settings or {}),
        'notices': list(notices),
        'signals': {name: stats.to_dict() for name, stats in result.signals.items()},
        'chattering': {'unit': result.chattering_unit,
                       'cutoff_hz': float(result.chattering_cutoff_hz),
                       'values': {name: float(v) for name, v in result.chattering.items()}},
        'provenance': provenance(),
    }


def save_results(path, result, label, settings=None, notices=()):
    """Write :func:`results_record` as JSON to ``path``."""
    record = results_record(result, label, settings, notices)
    with open(os.fspath(path), 'w', encoding='utf-8') as stream:
        json.dump(record, stream, indent=2, ensure_ascii=False)
        stream.write('\n')
    return record


def load_results(path):
    """
    Read one results file.

    Raises
    ------
    ValueError
        Missing, unreadable, or not a flexarm results file (one-line message).

    """
    path = os.fspath(path)
    try:
        with open(path, encoding='utf-8') as stream:
            record = json.load(stream)
    except FileNotFoundError:
        raise ValueError(f'results file {path!r} does not exist') from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f'results file {path!r} is not readable JSON '
                         f'({" ".join(str(exc).split())})') from None
    if not isinstance(record, dict) or record.get('format') != RESULTS_FORMAT:
        raise ValueError(f'{path!r} is not a flexarm results file (write one with '
                         '`flexarm evaluate ... --save-results FILE`)')
    if record.get('format_version', 0) > RESULTS_FORMAT_VERSION:
        raise ValueError(f'{path!r} has results format version {record["format_version"]}; '
                         f'this flexarm reads up to {RESULTS_FORMAT_VERSION}')
    if not isinstance(record.get('signals'), dict):
        raise ValueError(f'{path!r} has no signals')
    record.setdefault('chattering', {'unit': '', 'cutoff_hz': None, 'values': {}})
    return record


def _unique_labels(records):
    seen, labels = {}, []
    for record in records:
        label = record.get('label') or 'run'
        seen[label] = seen.get(label, 0) + 1
        labels.append(label if seen[label] == 1 else f'{label} ({seen[label]})')
    return labels


def comparison(records, metric):
    """
    Line runs up for one metric.

    Parameters
    ----------
    records : sequence of dict
        Loaded results files.
    metric : str
        One of :data:`METRICS`.

    Returns
    -------
    columns : list of tuple
        ``(signal, unit)`` in first-seen order.
    rows : list of tuple
        ``(label, [value or None per column])``.

    """
    if metric not in METRICS:
        raise ValueError(f'metric must be one of {", ".join(METRICS)}, got {metric!r}')
    columns = {}
    per_run = []
    for record in records:
        values = {}
        if metric == 'chattering':
            chattering = record['chattering']
            for name, value in chattering.get('values', {}).items():
                key = (name, chattering.get('unit', ''))
                columns.setdefault(key, None)
                values[key] = value
        else:
            for name, stats in record['signals'].items():
                key = (name, '' if metric == 'samples' else stats.get('unit', ''))
                columns.setdefault(key, None)
                values[key] = stats.get(metric)
        per_run.append(values)
    keys = list(columns)
    rows = [(label, [values.get(key) for key in keys])
            for label, values in zip(_unique_labels(records), per_run)]
    return keys, rows


def _cell(value):
    if value is None:
        return '–'
    if isinstance(value, int):
        return str(value)
    return f'{value:.5g}'


def _metric_title(metric):
    return {'ei': 'e.i.', 'chattering': 'chattering index'}.get(metric, metric)


def format_comparison(records, metrics=('rms', 'max', 'ei')):
    """Return aligned plain-text tables, one per metric (runs × signals)."""
    blocks = []
    for metric in metrics:
        keys, rows = comparison(records, metric)
        if not keys:
            continue
        header = [_metric_title(metric)] + [f'{name} [{unit}]' if unit else name
                                            for name, unit in keys]
        body = [[label] + [_cell(v) for v in values] for label, values in rows]
        widths = [max(len(r[i]) for r in [header] + body) for i in range(len(header))]
        lines = [' | '.join(c.ljust(widths[i]) if i == 0 else c.rjust(widths[i])
                            for i, c in enumerate(header)),
                 '-+-'.join('-' * w for w in widths)]
        lines += [' | '.join(c.ljust(widths[i]) if i == 0 else c.rjust(widths[i])
                             for i, c in enumerate(r)) for r in body]
        blocks.append('\n'.join(lines))
    return '\n\n'.join(blocks)


def write_comparison_csv(records, path):
    """
    Write every statistic of every run as long-form CSV.

    Columns: ``run, signal, unit, max, rms, ei, mean, std, samples, chattering``; a joint's
    chattering index sits in its own row's ``chattering`` column.

    """
    fields = ['run', 'signal', 'unit', 'max', 'rms', 'ei', 'mean', 'std', 'samples',
              'chattering']
    with open(os.fspath(path), 'w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, fieldnames=fields)
        writer.writeheader()
        for label, record in zip(_unique_labels(records), records):
            chattering = record['chattering'].get('values', {})
            for name, stats in record['signals'].items():
                row = {key: stats.get(key, '') for key in fields[2:9]}
                row.update(run=label, signal=name, chattering=chattering.get(name, ''))
                writer.writerow(row)


def write_comparison_markdown(records, path, metrics=('rms', 'max', 'ei')):
    """Write one Markdown table per metric (runs × signals)."""
    lines = []
    for metric in metrics:
        keys, rows = comparison(records, metric)
        if not keys:
            continue
        lines += [f'### {_metric_title(metric)}', '',
                  '| run | ' + ' | '.join(f'{n} [{u}]' if u else n for n, u in keys) + ' |',
                  '|---|' + '---:|' * len(keys)]
        lines += ['| ' + label + ' | ' + ' | '.join(_cell(v) for v in values) + ' |'
                  for label, values in rows]
        lines.append('')
    with open(os.fspath(path), 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines))


def write_comparison_json(records, path):
    """Write ``{"runs": [records...]}`` with unique labels."""
    runs = [dict(record, label=label) for label, record in zip(_unique_labels(records), records)]
    with open(os.fspath(path), 'w', encoding='utf-8') as stream:
        json.dump({'format': RESULTS_FORMAT + '-comparison', 'runs': runs}, stream, indent=2,
                  ensure_ascii=False)
        stream.write('\n')
