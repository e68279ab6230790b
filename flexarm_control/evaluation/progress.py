"""
A dependency-free progress bar for long bag reads, drawn on stderr.

It redraws at most ten times a second, only when the stream is a terminal (or when forced),
and erases itself when done, so piped output and test logs stay clean.
"""

import sys
import time

from flexarm_control.evaluation.closing import ClosedOnExit

__all__ = ['ProgressBar', 'MIN_MESSAGES_FOR_BAR']

#: Below this many messages a read is too short to be worth a bar.
MIN_MESSAGES_FOR_BAR = 200_000


class ProgressBar(ClosedOnExit):
    """
    Count work units (messages) and draw ``label [#####.....]  45%  1.2M/2.6M msgs``.

    Parameters
    ----------
    total : int
        Expected number of units; 0 or less draws a counter without percentage.
    label : str
        Text in front of the bar.
    stream : file, optional
        Where to draw; default ``sys.stderr``.
    enabled : bool or None, optional
        True draws always, False never, None (default) only when ``stream`` is a terminal and
        ``total`` reaches :data:`MIN_MESSAGES_FOR_BAR`.
    width : int, optional
        Number of bar cells. Default 30.
    interval : float, optional
        Minimum time between redraws, s. Default 0.1.

    """

    def __init__(self, total, label='reading', stream=None, enabled=None, width=30,
                 interval=0.1):
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self.stream, 'isatty', None)
            enabled = bool(isatty and isatty()) and total >= MIN_MESSAGES_FOR_BAR
        self.enabled = bool(enabled)
        self.total = int(total)
        self.label = label
        self.width = int(width)
        self.interval = float(interval)
        self.done = 0
        self._last_draw = -float('inf')
        self._drawn = False

    def update(self, units=1):
        """Add ``units`` finished units and redraw if the interval has passed."""
        self.done += int(units)
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last_draw >= self.interval:
            self._last_draw = now
            self._draw()

    def render(self):
        """Return the bar as text (no carriage return)."""
        count = f'{_short(self.done)}'
        if self.total > 0:
            fraction = min(1.0, self.done / self.total)
            cells = int(round(fraction * self.width))
            bar = '#' * cells + '.' * (self.width - cells)
            return (f'{self.label} [{bar}] {100.0 * fraction:3.0f}%  '
                    f'{count}/{_short(self.total)} msgs')
        return f'{self.label} {count} msgs'

    def _draw(self):
        self.stream.write('\r' + self.render())
        self.stream.flush()
        self._drawn = True

    def close(self):
        """Erase the bar (if one was drawn)."""
        if self._drawn:
            self.stream.write('\r' + ' ' * len(self.render()) + '\r')
            self.stream.flush()
            self._drawn = False


def _short(count):
    if count >= 1_000_000:
        return f'{count / 1e6:.1f}M'
    if count >= 10_000:
        return f'{count / 1e3:.0f}k'
    return str(count)
