"""The command line as a user in a terminal starts it, for the tests that press Ctrl-C."""

import os
import shutil
import signal
import subprocess
import sys

SMC_MJ = shutil.which("smc-mj")


def _terminal_sigint():
    """In the child: Ctrl-C as from a terminal. A parent that ignores SIGINT (pytest-xdist's
    workers do) passes the ignore on, and Python then installs no KeyboardInterrupt handler."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def popen(*args, env=None):
    """``smc-mj ARGS`` started in its own process group with Ctrl-C's default meaning
    (so ``os.killpg(proc.pid, signal.SIGINT)`` is a terminal's Ctrl-C, even when the
    tests run where SIGINT is ignored, as under ``nohup`` or a background CI job)."""
    cmd = [SMC_MJ] if SMC_MJ else [sys.executable, "-m", "smc_mj.cli"]
    return subprocess.Popen(
        [*cmd, *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **(env or {})},
        start_new_session=True,
        preexec_fn=_terminal_sigint,
    )
