"""
The benchmarks' common parts: a peer process, a Markdown table and the results as JSON.

Every benchmark prints its figures as a Markdown table (pasted into docs/performance.md as
is) and, with ``--json FILE``, writes the same figures for later comparison. The keys of
each benchmark's JSON are its own; this module only writes them. A benchmark that measures
against a second process of its own (an echo, a relay) runs this same script as that peer.
"""

import argparse
import contextlib
import json
import shutil
import sys
import tempfile


def add_json_option(parser):
    """Add the ``--json FILE`` option every benchmark takes."""
    parser.add_argument('--json', help='write the results to this file')


def add_keep_option(parser):
    """Add ``--keep``: keep each run's folder (bag, logs), which is removed by default."""
    parser.add_argument('--keep', action='store_true',
                        help="keep each run's folder (bag, logs, applied commands) in the "
                             'temporary directory; removed by default')


class RunFolders:
    """
    The run folders of a benchmark: removed together by :meth:`clean` unless ``keep``.

    A 60 s real-time run leaves 12 MB (its bag and logs): repeated benchmarks filled the
    temporary directory while nobody read them. For benchmarks whose runs are read after
    one another (a fault scenario compares its run with a healthy one); :func:`run_folder`
    serves one run at a time.
    """

    def __init__(self, keep=False):
        self.keep = keep
        self.paths = []

    def new(self, prefix):
        """Return a new temporary folder, removed by :meth:`clean` unless ``keep``."""
        path = tempfile.mkdtemp(prefix=prefix)
        self.paths.append(path)
        return path

    def clean(self):
        """Remove every folder made so far, unless ``keep``."""
        if not self.keep:
            for path in self.paths:
                shutil.rmtree(path, ignore_errors=True)
        self.paths = []


@contextlib.contextmanager
def run_folder(prefix, keep=False):
    """Yield a new temporary folder for one run; remove it at the end unless ``keep``."""
    folders = RunFolders(keep)
    try:
        yield folders.new(prefix)
    finally:
        folders.clean()


def parse_args_or_run_peer(parser, flag, peer_main):
    """
    Return the parsed command line, or run the benchmark's peer and exit.

    The benchmark starts its peer process as this same script with ``flag`` (hidden from
    ``--help``); given it, ``peer_main()`` runs instead of the benchmark, then the script
    exits with status 0.
    """
    parser.add_argument(flag, action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if getattr(args, flag.lstrip('-').replace('-', '_')):
        peer_main()
        sys.exit(0)
    return args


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
