"""
The decoded rows of a topic, block by block, and how they become one matrix per signal.

A block decoded by the numpy fast path or message by message is a :class:`Part`: receive
times, stamps, joint names (one tuple for all rows, or one per row) and the values of each
signal. Fast blocks with one layout are written into :class:`Preallocated` arrays sized
by the topic's message count; :func:`merge_parts` puts any parts into ``(n, nj)`` matrices
over the union of the joint names (NaN where a row does not carry a joint), after
:func:`without_repeated_names` left out the messages that name a joint twice.
"""

from dataclasses import dataclass
from typing import Optional

import numpy as np

from flexarm_control.evaluation.errors import BagError

__all__ = ['Part', 'Preallocated', 'SIGNALS', 'merge_parts', 'reorder',
           'without_repeated_names']

#: The signals a series keeps, besides its names and times.
SIGNALS = ('position', 'velocity', 'effort')


@dataclass
class Part:
    """The decoded rows of one block."""

    receive: np.ndarray
    stamp: Optional[np.ndarray]
    names: object            # tuple (all rows) or list of tuples (one per row)
    values: dict             # signal -> (k, w) matrix, list of vectors, or None


class Preallocated:
    """Fast blocks written into arrays sized by the topic's message count (no copies)."""

    def __init__(self, count, part):
        """Size the arrays by ``count`` rows and the layout of the first ``part``."""
        self.count, self.filled, self.names = count, 0, part.names
        self.receive = np.empty(count, dtype=np.int64)
        self.stamp = None if part.stamp is None else np.empty(count, dtype=np.int64)
        self.values = {key: None if block is None else np.empty((count, block.shape[1]))
                       for key, block in part.values.items()}

    def fits(self, part):
        """Return whether ``part`` has the names and layout of the arrays and room in them."""
        if not isinstance(part.names, tuple) or part.names != self.names:
            return False
        if self.filled + part.receive.size > self.count or (
                (part.stamp is None) != (self.stamp is None)):
            return False
        return all((block is None) == (self.values[key] is None) and (
            block is None or block.shape[1] == self.values[key].shape[1])
            for key, block in part.values.items())

    def add(self, part):
        """Write the rows of ``part`` after those already held."""
        rows = slice(self.filled, self.filled + part.receive.size)
        self.receive[rows] = part.receive
        if self.stamp is not None:
            self.stamp[rows] = part.stamp
        for key, block in part.values.items():
            if block is not None:
                self.values[key][rows] = block
        self.filled = rows.stop

    def as_part(self):
        """Return the rows held as one Part."""
        rows = slice(0, self.filled)
        return Part(self.receive[rows], None if self.stamp is None else self.stamp[rows],
                    self.names, {key: None if block is None else block[rows]
                                 for key, block in self.values.items()})


def _repeats(names):
    return len(set(names)) != len(names)


def without_repeated_names(parts):
    """
    Return the parts without the rows whose message names a joint more than once.

    Returns
    -------
    (list of Part, int)
        The kept parts and the number of rows left out.

    """
    kept, left_out = [], 0
    for part in parts:
        if isinstance(part.names, tuple):  # one name list for every row of the part
            if _repeats(part.names):
                left_out += part.receive.size
            else:
                kept.append(part)
            continue
        rows = [i for i, names in enumerate(part.names) if not _repeats(names)]
        if len(rows) == len(part.names):
            kept.append(part)
            continue
        left_out += len(part.names) - len(rows)
        if not rows:
            continue
        index = np.array(rows, dtype=np.int64)
        kept.append(Part(
            part.receive[index], None if part.stamp is None else part.stamp[index],
            [part.names[i] for i in rows],
            {key: None if value is None else [value[i] for i in rows]
             if isinstance(value, list) else value[index]
             for key, value in part.values.items()}))
    return kept, left_out


def reorder(series, order):
    """Put the rows of ``series`` in ``order`` (in place)."""
    for name in ('receive_ns', 'stamp_ns', 'position', 'velocity', 'effort'):
        value = getattr(series, name)
        if value is not None:
            setattr(series, name, value[order])


def merge_parts(topic, parts):
    """Put the blocks' rows into (n, nj) matrices over the union of the joint names."""
    fixed = [p for p in parts if isinstance(p.names, tuple)]
    if len(fixed) == len(parts) and len({p.names for p in parts}) == 1:
        names = parts[0].names
        if len(set(names)) != len(names):
            raise BagError(f'{topic}: a message names a joint twice ({list(names)})')
        values = {}
        for key in SIGNALS:
            blocks = [p.values[key] for p in parts]
            if any(b is None for b in blocks):
                values[key] = None
                continue
            widths = {b.shape[1] for b in blocks}
            if len(widths) == 1:
                width = widths.pop()
                if width and names and width != len(names):
                    raise BagError(f'{topic}: {width} {key} values for {len(names)} joint '
                                   'names')
                values[key] = (None if width == 0 else blocks[0] if len(blocks) == 1
                               else np.concatenate(blocks))
                continue
            values[key] = None  # widths differ between blocks: merged row by row below
            break
        else:
            return names, values
    return _merge_rows(topic, parts)


def _merge_rows(topic, parts):
    """Merge the general case: names and widths that vary from message to message."""
    names_per_row = []
    for part in parts:
        count = part.receive.size
        names_per_row.extend([part.names] * count if isinstance(part.names, tuple)
                             else part.names)
    distinct = set(names_per_row)
    if len(distinct) > 1 and () in distinct:
        raise BagError(f'{topic}: some messages name their joints and others do not')
    order = {}
    for names in distinct if len(distinct) == 1 else dict.fromkeys(names_per_row):
        if len(set(names)) != len(names):
            raise BagError(f'{topic}: a message names a joint twice ({list(names)})')
        for name in names:
            order.setdefault(name, len(order))
    names_all = tuple(order)
    count = len(names_per_row)
    values = {}
    for key in SIGNALS:
        rows = []
        for part in parts:
            block = part.values[key]
            if block is None:
                rows = None
                break
            rows.extend(list(block) if isinstance(block, np.ndarray) else block)
        sizes = None if rows is None else np.fromiter(map(len, rows), dtype=np.int64,
                                                      count=count)
        if sizes is None or not np.any(sizes):
            values[key] = None
            continue
        width = len(names_all) if names_all else int(sizes.max())
        matrix = np.full((count, width), np.nan)
        columns_of = {}
        for index, row in enumerate(rows):
            if row.size == 0:
                continue
            if names_all:
                names = names_per_row[index]
                if row.size != len(names):
                    raise BagError(f'{topic} message {index}: {row.size} {key} values for '
                                   f'{len(names)} joint names')
                columns = columns_of.get(names)
                if columns is None:
                    columns = columns_of[names] = np.array([order[n] for n in names])
                matrix[index, columns] = row
            else:
                matrix[index, :row.size] = row
        values[key] = matrix
    return names_all, values
