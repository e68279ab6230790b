"""
A child process of the tests (a node, ``ros2 run``, ``ros2 launch``) with its output kept.

:class:`CapturedProcess` keeps every line the process writes (stdout and stderr) in
``lines`` as it comes, for a test to wait on or show when it fails, and stops it with
SIGINT as a terminal would (SIGKILL only if it hangs).
"""

import os
import signal
import subprocess
import threading


class CapturedProcess:
    """
    A child process whose output lines are kept in ``lines``.

    With ``own_group`` it starts a process group of its own, which :meth:`stop` signals as
    a whole (``ros2 run`` does not forward SIGINT to the node it starts).
    """

    def __init__(self, cmd, env, own_group=False):
        self._own_group = own_group
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, env=env, start_new_session=own_group)
        self.lines = []
        self._reader = threading.Thread(target=self._pump, daemon=True)
        self._reader.start()

    def _pump(self):
        for line in self.proc.stdout:
            self.lines.append(line)

    def _signal(self, signum):
        if self._own_group:
            os.killpg(self.proc.pid, signum)
        else:
            self.proc.send_signal(signum)

    def stop(self, timeout=60):
        """SIGINT, then SIGKILL if it has not exited after ``timeout`` s; return the exit code."""
        if self.proc.poll() is None:
            self._signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self._signal(signal.SIGKILL)
                self.proc.wait()
        self._reader.join(timeout=5)
        return self.proc.returncode
