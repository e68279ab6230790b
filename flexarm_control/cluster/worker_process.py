"""
Imported first by the fork server local workers are forked from: the workers ignore SIGINT.

Ctrl-C in a terminal signals the whole foreground process group: the command, and the
local cluster's workers with it, which died printing Dask's ``KeyboardInterrupt``
tracebacks while the command was closing them. The command handles the interrupt (it
closes the cluster, whose nannies end the workers, and exits 130); a worker whose command
died without closing it ends through Dask's own check that its parent is alive. The fork
server keeps the handler it found after its imports and gives it to every child it forks.
"""

import signal

signal.signal(signal.SIGINT, signal.SIG_IGN)
