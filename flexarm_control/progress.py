"""
The project's one progress bar: tqdm on a terminal, nothing elsewhere.

Every long piece of work (a bag read, the runs of a study or sweep, a fleet evaluation)
shows its progress through :class:`ProgressBar`. It draws only when asked to or when its
stream is a terminal, so piped output and test logs stay clean; tqdm is imported only
when a bar is drawn (a node's start-up does not pay for it).
"""

import sys

__all__ = ['ProgressBar']


class ProgressBar:
    """
    Count finished units and draw ``label:  45%|####      | 1.2M/2.6M [00:03<00:04, ...]``.

    Parameters
    ----------
    total : int
        Expected number of units; 0 or less draws a counter without percentage.
    label : str
        Text in front of the bar.
    unit : str, optional
        What is counted (``msgs``, ``run``).
    stream : file, optional
        Where to draw; default ``sys.stderr``.
    enabled : bool or None, optional
        True draws always, False never, None (default) only when ``stream`` is a terminal
        and ``total`` reaches ``min_total``.
    min_total : int, optional
        With ``enabled=None``: below this total the work is too short for a bar.
    leave : bool, optional
        Keep the finished bar on the terminal (True) or erase it (False, default).
    unit_scale : bool, optional
        Counts with SI prefixes (``1.2M``), for counts in the millions.
    interval : float, optional
        Minimum time between redraws, s. Default 0.1.

    """

    def __init__(self, total, label='', unit='it', stream=None, enabled=None, min_total=0,
                 leave=False, interval=0.1, unit_scale=False):
        self.stream = sys.stderr if stream is None else stream
        self.total = int(total)
        if enabled is None:
            isatty = getattr(self.stream, 'isatty', None)
            enabled = bool(isatty and isatty()) and self.total >= min_total
        self.enabled = bool(enabled)
        self.done = 0
        self._bar = None
        if self.enabled:
            from tqdm import tqdm
            self._bar = tqdm(total=self.total if self.total > 0 else None, desc=label,
                             unit=unit, unit_scale=unit_scale, file=self.stream, leave=leave,
                             mininterval=interval, dynamic_ncols=True)

    def update(self, units=1):
        """Add ``units`` finished units (redrawn at most every ``interval``)."""
        self.done += int(units)
        if self._bar is not None:
            self._bar.update(int(units))

    def set_postfix(self, **values):
        """Show ``key=value`` pairs after the bar (drawn with the next update)."""
        if self._bar is not None:
            self._bar.set_postfix(refresh=False, **values)

    def render(self):
        """Return the bar as text (empty when not drawn)."""
        return str(self._bar) if self._bar is not None else ''

    def close(self):
        """End the bar (erased unless ``leave``)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self):
        """Return the bar itself."""
        return self

    def __exit__(self, *exc_info):
        """Close the bar; let any exception of the block propagate."""
        self.close()
        return False
