"""Start a command as a terminal's foreground job would get it, for the tests that stop one
with Ctrl-C or SIGTERM.

A process inherits ignored signals across exec, and Python installs no KeyboardInterrupt
handler when it starts with SIGINT ignored. A test suite started in the background of a
non-interactive shell (``bash .ci/run &``, ``nohup``) has SIGINT and SIGQUIT ignored, so a
child started plainly from it would never see the Ctrl-C the test sends: measured, the
sweep then runs all its samples and exits 0. The child here resets both to their
defaults and then execs the command; preexec_fn would do it too, but is unsafe in a
process with threads (a test's Dask cluster).
"""

from __future__ import annotations

import subprocess
import sys

_RESET = ("import os, signal, sys; "
          "signal.signal(signal.SIGINT, signal.SIG_DFL); "
          "signal.signal(signal.SIGQUIT, signal.SIG_DFL); "
          "os.execv(sys.argv[1], sys.argv[1:])")


def popen_as_from_a_terminal(command: list[str], **kwargs) -> subprocess.Popen:
    """``subprocess.Popen(command, **kwargs)`` with SIGINT and SIGQUIT at their defaults."""
    return subprocess.Popen([sys.executable, "-c", _RESET, *command], **kwargs)
