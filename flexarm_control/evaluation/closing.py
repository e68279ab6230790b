"""The ``with`` block of the evaluation's objects that hold something open: it ends in close()."""

__all__ = ['ClosedOnExit']


class ClosedOnExit:
    """
    A base for objects used as ``with obj:``: the block gets ``obj`` and ends in ``close()``.

    The subclass defines ``close()`` (what it releases: bag files, a drawn progress bar);
    an exception raised in the block still propagates.
    """

    def __enter__(self):
        """Return the object itself."""
        return self

    def __exit__(self, *exc_info):
        """Call ``close()``; let any exception of the block propagate."""
        self.close()
        return False
