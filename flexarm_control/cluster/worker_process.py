"""
Imported first by the fork server local workers are forked from: they ignore SIGINT, it ends fast.

Ctrl-C in a terminal signals the whole foreground process group: the command, and the
local cluster's workers with it, which died printing Dask's ``KeyboardInterrupt``
tracebacks while the command was closing them. The command handles the interrupt (it
closes the cluster, whose nannies end the workers, and exits 130); a worker whose command
died without closing it ends through Dask's own check that its parent is alive. The fork
server keeps the handler it found after its imports and gives it to every child it forks.

The server itself ends when its command has (its end of the server's pipe closes). It
holds the command's stdout and stderr, so a reader of the command's output (``| tee``, a
``subprocess`` capturing it) waits for the server too: its interpreter's finalization
(the heap of Dask, MuJoCo and matplotlib it imported) took 0.5 s of that. The server has
nothing to finalize (its children are forked with ``os.fork`` and end with ``os._exit``;
the socket and its folder are the command's), so once the atexit handlers registered
after this module's import have run, it flushes its streams and leaves at once.
"""

import atexit
import os
import signal
import sys


def _imported_by_fork_server():
    """Whether multiprocessing's fork server is importing this module (its preload)."""
    from multiprocessing import forkserver
    frame = sys._getframe()
    while frame is not None:
        if frame.f_code is forkserver.main.__code__:
            return True
        frame = frame.f_back
    return False


_SERVER_PID = os.getpid()


def _leave_now():
    """End the fork server without finalizing its interpreter (its children: no effect)."""
    if os.getpid() != _SERVER_PID:
        return
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # closed, or its reader gone
            pass
    os._exit(0)


# Only there: any other importer (a documentation tool, a test) keeps Ctrl-C and its exit.
if _imported_by_fork_server():
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    atexit.register(_leave_now)
