"""
The benchmarks' common tail: a Markdown table on stdout and the results as a JSON file.

Every benchmark prints its figures as a Markdown table (pasted into docs/performance.md as
is) and, with ``--json FILE``, writes the same figures for later comparison. The keys of
each benchmark's JSON are its own; this module only writes them.
"""

import json


def add_json_option(parser):
    """Add the ``--json FILE`` option every benchmark takes."""
    parser.add_argument('--json', help='write the results to this file')


def print_table(header, rows):
    """
    Print a Markdown table.

    Parameters
    ----------
    header : sequence of str
        The column titles.
    rows : iterable of sequence
        One sequence of already formatted cells per row.

    """
    print('| ' + ' | '.join(header) + ' |')
    print('|' + '---|' * len(header))
    for row in rows:
        print('| ' + ' | '.join(str(cell) for cell in row) + ' |')


def write_json(path, results, announce=True):
    """
    Write ``results`` as indented JSON to ``path`` (nothing when ``path`` is None).

    Parameters
    ----------
    path : str or None
        The ``--json`` option's value.
    results : dict
        The figures, keyed as the benchmark names them.
    announce : bool
        Print where they were written.

    """
    if not path:
        return
    with open(path, 'w') as f:
        json.dump(results, f, indent=2)
    if announce:
        print(f'\nwritten to {path}')
