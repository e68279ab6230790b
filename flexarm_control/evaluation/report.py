"""
The one report writer of the evaluation.

The terminal report, tables (text, CSV, JSON, Markdown), plots and results files of an
evaluation, for any bag and for the plain loop alike. The table writers (``write_csv``,
``write_json``, ``write_markdown``) take the :class:`EvaluationResult` to write and the
output file's ``path`` (str or os.PathLike), which they overwrite.
"""

import csv
import json
import os

import numpy as np

from flexarm_control.evaluation.results import save_results
from flexarm_control.provenance import provenance

__all__ = ['headless_pyplot', 'format_table', 'format_report', 'write_csv', 'write_json',
           'write_markdown', 'write_tables', 'plot_tracking', 'plot_error_histogram',
           'write_reports', 'write_outputs', 'save_figure', 'REPORT_FILES', 'OUTPUT_FILES']


def headless_pyplot():
    """
    Return ``matplotlib.pyplot`` on the Agg backend (no display on test or robot machines).

    Imported where a figure is drawn, never at module import: matplotlib costs a process
    about a second, and the nodes, the recorder and the command line draw nothing.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def save_figure(figure, path, dpi, format=None):
    """
    Lay ``figure`` out tightly, write it at ``dpi`` and close it; return ``path``.

    ``path``: a file name or a binary file object. ``format``: the file's (default: from
    the path's extension, as ``savefig`` chooses; PNG for a file object).

    ``tight_layout`` leaves a placeholder layout engine on the figure, and ``savefig``
    draws a figure that has one an extra time before drawing it into the file: removing it
    saves 15-20 % of a study's figure time (the same pixels).
    """
    figure.tight_layout()
    figure.set_layout_engine(None)
    figure.savefig(path if hasattr(path, 'write') else os.fspath(path), format=format, dpi=dpi)
    headless_pyplot().close(figure)
    return path


#: Files :func:`write_reports` writes into a folder.
REPORT_FILES = ('metrics.csv', 'metrics.json', 'metrics.md', 'tracking.png',
                'error_histogram.png')
#: Files :func:`write_outputs` writes (the reports and the results file).
OUTPUT_FILES = REPORT_FILES + ('results.json',)
_DECODER_TEXT = {'numpy': 'numpy fast path', 'deserialize': 'deserialized',
                 'numpy+deserialize': 'numpy fast path, some blocks deserialized'}

_HEADER = ('signal', 'unit', 'max', 'rms', 'e.i.', 'mean', 'std')


def _number(value: float) -> str:
    return f'{value:.5g}'


def _table_rows(result) -> list:
    rows = []
    for name, stats in result.signals.items():
        rows.append((name, stats.unit, _number(stats.max), _number(stats.rms),
                     _number(stats.ei), _number(stats.mean), _number(stats.std)))
    return rows


def _chattering_rows(result) -> list:
    return [(f'chattering {name}', result.chattering_unit, _number(value))
            for name, value in result.chattering.items()]


def format_table(result, title: str = '') -> str:
    """
    Format the result as an aligned plain-text table.

    Parameters
    ----------
    result : EvaluationResult
        Evaluation to show.
    title : str, optional
        Line printed above the table.

    Returns
    -------
    str
        Columns ``signal | unit | max | rms | e.i. | mean | std``, followed
        (if efforts were given) by a chattering block with one
        ``chattering <joint> | unit | index`` row per joint; the block
        header states the high-pass cut-off.

    """
    rows = _table_rows(result)
    chatter = _chattering_rows(result)
    chatter_header = (f'chattering (>{result.chattering_cutoff_hz:g} Hz)', 'unit', 'index')
    widths = [len(h) for h in _HEADER]
    for row in rows + chatter + ([chatter_header] if chatter else []):
        for column, cell in enumerate(row):
            widths[column] = max(widths[column], len(cell))

    def line(cells) -> str:
        padded = [cell.ljust(widths[i]) if i < 2 else cell.rjust(widths[i])
                  for i, cell in enumerate(cells)]
        return ' | '.join(padded).rstrip()

    separator = '-+-'.join('-' * width for width in widths)
    lines = []
    if title:
        lines.append(title)
    lines += [line(_HEADER), separator]
    lines += [line(row) for row in rows]
    if chatter:
        lines.append(separator)
        lines.append(line(chatter_header))
        lines += [line(row) for row in chatter]
    return '\n'.join(lines)


def write_csv(result, path) -> None:
    """
    Write the result as CSV to ``path``.

    Columns: ``kind, name, unit, max, rms, ei, mean, std, samples, value, cutoff_hz``;
    ``kind`` is ``error`` (statistics filled) or ``chattering`` (``value`` and
    ``cutoff_hz`` filled).
    """
    fields = ['kind', 'name', 'unit', 'max', 'rms', 'ei', 'mean', 'std', 'samples',
              'value', 'cutoff_hz']
    with open(os.fspath(path), 'w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, fieldnames=fields)
        writer.writeheader()
        for name, stats in result.signals.items():
            row = stats.to_dict()
            row.update(kind='error', name=name, value='', cutoff_hz='')
            writer.writerow({key: row[key] for key in fields})
        for name, value in result.chattering.items():
            writer.writerow({'kind': 'chattering', 'name': name,
                             'unit': result.chattering_unit, 'value': value,
                             'cutoff_hz': result.chattering_cutoff_hz})


def write_json(result, path) -> None:
    """Write ``result.to_json_dict()`` to ``path`` as indented JSON, with its ``provenance``."""
    with open(os.fspath(path), 'w', encoding='utf-8') as stream:
        json.dump({**result.to_json_dict(), 'provenance': provenance()}, stream, indent=2,
                  ensure_ascii=False)
        stream.write('\n')


def write_markdown(result, path, title: str = '') -> None:
    """Write the result as Markdown tables to ``path``, under the heading ``title`` if any."""
    lines = []
    if title:
        lines += [f'## {title}', '']
    lines.append('| ' + ' | '.join(_HEADER) + ' |')
    lines.append('|' + '|'.join(['---'] * 2 + ['---:'] * 5) + '|')
    lines += ['| ' + ' | '.join(row) + ' |' for row in _table_rows(result)]
    if result.chattering:
        lines += ['', f'Chattering index (high-pass {result.chattering_cutoff_hz:g} Hz):', '',
                  '| joint | unit | index |', '|---|---|---:|']
        lines += [f'| {name} | {result.chattering_unit} | {_number(value)} |'
                  for name, value in result.chattering.items()]
    with open(os.fspath(path), 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines) + '\n')


def plot_tracking(times, errors: dict, error_units: dict, efforts: dict, effort_unit: str,
                  path, title: str = '', effort_times=None) -> None:
    """
    Plot error signals and efforts against time into a PNG file.

    Parameters
    ----------
    times : array_like, shape (N,)
        Time stamps in seconds.
    errors : dict of str to array_like
        One subplot per error signal.
    error_units : dict of str to str
        Unit of every error signal (y-axis label).
    efforts : dict of str to array_like
        Effort per joint, all drawn in the last subplot (omitted if empty).
    effort_unit : str
        Unit of the efforts.
    path : str or os.PathLike
        Output PNG file.
    title : str, optional
        Figure title.
    effort_times : array_like, optional
        Times of the efforts, s (default ``times``).

    """
    time_axis = np.asarray(times, dtype=float)
    effort_axis = time_axis if effort_times is None else np.asarray(effort_times, dtype=float)
    panel_count = len(errors) + (1 if efforts else 0)
    if panel_count == 0:
        raise ValueError('nothing to plot: errors and efforts are both empty')
    plt = headless_pyplot()
    figure, axes = plt.subplots(panel_count, 1, sharex=True, squeeze=False,
                                figsize=(8.0, 2.2 * panel_count + 0.6))
    axes = axes[:, 0]
    for axis, (name, series) in zip(axes, errors.items()):
        axis.plot(time_axis, np.asarray(series, dtype=float), linewidth=0.8)
        axis.set_ylabel(f'{name} error [{error_units.get(name, "")}]')
        axis.grid(True, alpha=0.3)
    if efforts:
        axis = axes[-1]
        for name, series in efforts.items():
            axis.plot(effort_axis, np.asarray(series, dtype=float), linewidth=0.8, label=name)
        axis.set_ylabel(f'effort [{effort_unit}]')
        axis.legend(loc='upper right', fontsize='small')
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel('time since the first reference [s]')
    if title:
        figure.suptitle(title)
    save_figure(figure, path, dpi=110, format='png')


def plot_error_histogram(result, path, title='', bins=60):
    """Plot a histogram of the error of every signal (one panel each) into a PNG file."""
    signals = [(name, result.error_series[name], stats.unit)
               for name, stats in result.signals.items()]
    columns = min(3, len(signals))
    rows = -(-len(signals) // columns)
    plt = headless_pyplot()
    figure, axes = plt.subplots(rows, columns, squeeze=False,
                                figsize=(3.6 * columns, 2.6 * rows + 0.6))
    for axis in axes.ravel()[len(signals):]:
        axis.set_visible(False)
    for axis, (name, error, unit) in zip(axes.ravel(), signals):
        values = np.asarray(error, dtype=float)
        axis.hist(values[np.isfinite(values)], bins=bins)
        axis.set_xlabel(f'{name} error [{unit}]')
        axis.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel('samples')
    figure.suptitle(title or 'error distribution')
    save_figure(figure, path, dpi=110, format='png')


def write_tables(result, json_path=None, csv_path=None, markdown_path=None, title=''):
    """Write the metrics tables that were asked for; return the paths written."""
    written = []
    for path, write in ((json_path, write_json), (csv_path, write_csv),
                        (markdown_path, write_markdown)):
        if path:
            if write is write_markdown:
                write(result, path, title=title)
            else:
                write(result, path)
            written.append(os.fspath(path))
    return written


def write_reports(result, output_dir, title=''):
    """
    Write the metrics tables and the plots of one result into ``output_dir``.

    Parameters
    ----------
    result : EvaluationResult
        Metrics of one run (its error and effort series are drawn).
    output_dir : str or os.PathLike
        Created if missing.
    title : str
        Heading of the Markdown file and the figures.

    Returns
    -------
    dict of str to str
        File name (:data:`REPORT_FILES`) to written path.

    """
    os.makedirs(output_dir, exist_ok=True)
    paths = {name: os.path.join(os.fspath(output_dir), name) for name in REPORT_FILES}
    write_csv(result, paths['metrics.csv'])
    write_json(result, paths['metrics.json'])
    write_markdown(result, paths['metrics.md'], title=title)
    units = {name: stats.unit for name, stats in result.signals.items()}
    plot_tracking(result.times, result.error_series, units, result.effort_series,
                  result.chattering_unit, paths['tracking.png'], title=title,
                  effort_times=result.effort_times)
    plot_error_histogram(result, paths['error_histogram.png'], title=title)
    return paths


def write_outputs(evaluation, output_dir, label, title=''):
    """
    Write :func:`write_reports` and the results file (``results.json``) of an evaluation.

    Returns
    -------
    dict of str to str
        File name (:data:`OUTPUT_FILES`) to path.

    """
    paths = write_reports(evaluation.result, output_dir, title=title or label)
    paths['results.json'] = os.path.join(os.fspath(output_dir), 'results.json')
    save_results(paths['results.json'], evaluation.result, label, evaluation.settings,
                 evaluation.notices)
    return paths


def _topic_line(entry):
    what = entry['topic'] + (f':{entry["field"]}' if entry['field'] else '')
    unit = 'goals' if entry['kind'] == 'trajectory' else 'msgs'
    return (f'{what} ({entry["type"]}, {entry["messages"]} {unit}, '
            f'{_DECODER_TEXT.get(entry["decoder"], entry["decoder"])})')


def _goals_line(goals):
    start = {'receipt': 'on receipt (zero stamps)', 'stamp': 'at their header stamps'}.get(
        goals['start'], f'at their {goals["start"]}')
    parts = [f'{goals["accepted"]} executed', f'{goals["superseded"]} superseded before their '
             'last point']
    if goals['rejected']:
        parts.append(f'{goals["rejected"]} rejected')
    source = ('the measured position' if goals['goal_from'] == 'measured'
              else 'the previous reference')
    return (f'{", ".join(parts)}; goals start {start} and are followed from {source}, as '
            'joint_trajectory_controller does')


def format_report(evaluation, title=''):
    """
    Return the terminal report: what was compared, how, and the metrics table.

    Parameters
    ----------
    evaluation : Evaluation
        What :func:`~flexarm_control.evaluation.pipeline.evaluate_bag` returned.
    title : str, optional
        First line (e.g. the bag path).

    Returns
    -------
    str

    """
    settings = evaluation.settings
    interp = settings['interp'] + (' (default for this reference)'
                                   if settings['interp_default'] else '')
    lines = [title] if title else []
    if evaluation.bag:
        lines.append(f'bag:       {evaluation.bag}')
    for role in ('reference', 'measured', 'effort'):
        if role in evaluation.topics:
            lines.append(f'{role + ":":<10} {_topic_line(evaluation.topics[role])}')
    if 'goals' in settings:
        lines.append(f'goals:     {_goals_line(settings["goals"])}')
    lines.append(f'time:      {settings["time_source"]} clock; reference taken by {interp}; '
                 f'joints matched by {settings["matching"]}')
    span = evaluation.result.times
    nan = settings.get('nan_left_out') or {}
    nan_text = ('; NaN values left out: ' + ', '.join(f'{n} of {j}' for j, n in nan.items())
                if nan else '')
    lines.append(f'samples:   {settings["samples"]} from {span[0]:.3f} s to {span[-1]:.3f} s '
                 f'after the first reference ({settings["left_out"]} before it left out'
                 f'{nan_text})')
    lines.append(f'errors:    reference - measured in {settings["unit"]}; e.i. = mean|e| + '
                 '3 std|e|; std is the population std (ddof=0)')
    lines.append('')
    lines.append(format_table(evaluation.result))
    return '\n'.join(lines)
