"""Text, file and plot reports of an :class:`EvaluationResult`."""

import csv
import json
import os

import matplotlib
matplotlib.use('Agg')  # headless: no display on the test or robot machines
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ['format_table', 'write_csv', 'write_json', 'write_markdown', 'plot_tracking']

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
    Write the result as CSV.

    Parameters
    ----------
    result : EvaluationResult
        Evaluation to write.
    path : str or os.PathLike
        Output file. Columns: ``kind, name, unit, max, rms, ei, mean, std,
        samples, value, cutoff_hz``; ``kind`` is ``error`` (statistics
        filled) or ``chattering`` (``value`` and ``cutoff_hz`` filled).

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
    """
    Write ``result.to_json_dict()`` as indented JSON.

    Parameters
    ----------
    result : EvaluationResult
        Evaluation to write.
    path : str or os.PathLike
        Output file.

    """
    with open(os.fspath(path), 'w', encoding='utf-8') as stream:
        json.dump(result.to_json_dict(), stream, indent=2, ensure_ascii=False)
        stream.write('\n')


def write_markdown(result, path, title: str = '') -> None:
    """
    Write the result as Markdown tables.

    Parameters
    ----------
    result : EvaluationResult
        Evaluation to write.
    path : str or os.PathLike
        Output file.
    title : str, optional
        Heading placed above the tables.

    """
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
                  path, title: str = '') -> None:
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

    """
    time_axis = np.asarray(times, dtype=float)
    panel_count = len(errors) + (1 if efforts else 0)
    if panel_count == 0:
        raise ValueError('nothing to plot: errors and efforts are both empty')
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
            axis.plot(time_axis, np.asarray(series, dtype=float), linewidth=0.8, label=name)
        axis.set_ylabel(f'effort [{effort_unit}]')
        axis.legend(loc='upper right', fontsize='small')
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel('time [s]')
    if title:
        figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(os.fspath(path), format='png', dpi=110)
    plt.close(figure)
