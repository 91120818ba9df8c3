"""What the commands share: number formatting, the progress bars, and a block with
``SMC_MJ_COMPILED`` set."""

from __future__ import annotations


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.4g}"


def _setting(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _close_bar() -> None:
    """End a progress line left open (a run that ended early or failed)."""
    from smc_mj.outputs import progress

    progress.close_all()


def _progress(label: str):
    from smc_mj.outputs import progress

    return progress.callback(label)


class _compiled_mode:
    """``with _compiled_mode("1"):`` sets SMC_MJ_COMPILED for the block."""

    def __init__(self, value: str):
        self.value = value

    def __enter__(self):
        import os

        from smc_mj.harness import compiled

        self.saved = os.environ.get(compiled.ENV)
        os.environ[compiled.ENV] = self.value

    def __exit__(self, *exc):
        import os

        from smc_mj.harness import compiled

        if self.saved is None:
            os.environ.pop(compiled.ENV, None)
        else:
            os.environ[compiled.ENV] = self.saved
