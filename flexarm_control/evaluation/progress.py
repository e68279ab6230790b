"""
What a bag read shows of its progress: a bar of messages, for reads long enough to need one.

The bar itself is the project's one (:class:`flexarm_control.progress.ProgressBar`); this
module holds the evaluation's policy: counted in messages, drawn on a terminal only for
reads of :data:`MIN_MESSAGES_FOR_BAR` or more (or when asked), erased when done.
"""

from flexarm_control.progress import ProgressBar

__all__ = ['reading_bar', 'no_progress', 'MIN_MESSAGES_FOR_BAR']

#: Below this many messages a read is too short to be worth a bar.
MIN_MESSAGES_FOR_BAR = 200_000


def reading_bar(total, label='reading', stream=None, enabled=None):
    """
    Return the bar of a read of ``total`` messages.

    ``enabled``: True draws always, False never, None (default) on a terminal for reads
    of :data:`MIN_MESSAGES_FOR_BAR` messages or more.
    """
    return ProgressBar(total, label, unit='msgs', stream=stream, enabled=enabled,
                       min_total=MIN_MESSAGES_FOR_BAR, unit_scale=True)


def no_progress(total=0, label=''):
    """Return a bar that counts and never draws."""
    return ProgressBar(total, label, enabled=False)
