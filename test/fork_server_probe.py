"""
A module for the workers' fork server to import (``test_cluster``): how the server ends.

It notes in the file ``$FLEXARM_PROBE_FILE`` that its atexit handler ran, and holds an
object that notes its own finalization, which a server leaving at once never reaches.
"""

import atexit
import os

_FILE = os.environ['FLEXARM_PROBE_FILE']


def _note(what):
    with open(_FILE, 'a', encoding='utf-8') as f:
        f.write(what + '\n')


class _Finalized:
    def __del__(self):
        _note('finalized')


_held = _Finalized()
atexit.register(_note, 'atexit')
