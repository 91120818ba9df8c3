"""The ``smc-mj`` command line.
The commands: may import every other part of smc_mj; nothing in the package imports them.

Exit codes: 0 ok; 1 a check failed or a plant diverged (a sweep: any run failed a
check, diverged or failed, unless ``--allow-failures``); 2 bad input or environment
(one line, no traceback); 3 a bug in smc_mj (one line saying so, then its traceback); 130
interrupted.
"""

from __future__ import annotations

import sys

from smc_mj.cli.common import _close_bar
from smc_mj.cli.parser import DESCRIPTION, EXIT_CODES, build_parser  # noqa: F401
from smc_mj.cli.study import SAMPLER_CHOICES  # noqa: F401  (importable from here too)
from smc_mj.errors import SmcMjError

#: the exit code of an unexpected exception (a bug)
INTERNAL_ERROR = 3
#: where a bug is reported
BUG_REPORT = "the smc_mj issue tracker, or its maintainers"


def _quiet_libraries() -> None:
    """MuJoCo's warnings reach Python through absl's logger; the plant turns each into a
    :class:`~smc_mj.errors.PlantDiverged` (one line), so absl's copy is not printed."""
    import logging

    logging.getLogger("absl").setLevel(logging.ERROR)


def _exit_interrupted() -> None:
    """End an interrupted command line now (exit 130), its output flushed: the process
    pools whose workers Ctrl-C killed are not joined at exit, where the pool's feeder thread
    can block forever on a pipe no killed worker reads (it did, under load)."""
    import os

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(130)


def _from_ctrl_c(err: BaseException) -> bool:
    """Whether ``err`` was raised while a KeyboardInterrupt was being handled, or because of
    one (its ``__context__``/``__cause__`` chain holds one)."""
    seen: set[int] = set()
    e: BaseException | None = err
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _quiet_libraries()
    from smc_mj.outputs import progress

    progress.QUIET["on"] = args.quiet
    try:
        from smc_mj.harness.compiled import mode

        mode()  # a bad SMC_MJ_COMPILED is the environment's error, before any file is read
        return args.func(args)
    except SmcMjError as err:
        _close_bar()
        print(f"smc-mj: {err}", file=sys.stderr)
        if err.exit_code == 130 and argv is None:
            _exit_interrupted()
        return err.exit_code
    except KeyboardInterrupt:
        _close_bar()
        print("smc-mj: interrupted; nothing was written to the run's output", file=sys.stderr)
        if argv is None:
            _exit_interrupted()
        return 130
    except BrokenPipeError:  # the reader went away (smc-mj list | head): not an error of ours
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as err:  # not the input's fault: a bug, shown as one
        import traceback

        _close_bar()
        if _from_ctrl_c(err):  # a library turned the Ctrl-C into an error of its own
            print("smc-mj: interrupted; nothing was written to the run's output", file=sys.stderr)
            if argv is None:
                _exit_interrupted()
            return 130
        print(
            f"smc-mj: internal error, a bug in smc_mj rather than in your input; please report it "
            f"({BUG_REPORT}) with the command line and the traceback below",
            file=sys.stderr,
        )
        traceback.print_exc()
        return INTERNAL_ERROR
