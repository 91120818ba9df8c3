"""Progress bars for every long stage (tqdm), on stderr, closed cleanly.

One format everywhere: ``label [##########          ]  33.3 %  1/3  ETA 4.2 s``. A bar
that ends early (an ABS run that stops when the wheel does) is closed where it is, with
its line ended, so nothing runs onto it; :func:`close_all` ends any bar left open when a
command fails. ``QUIET`` (the CLI's ``--quiet``) turns them all off for CI logs. On a
terminal the bar redraws in place; elsewhere tqdm's throttled updates are printed.
"""

from __future__ import annotations

import sys

from tqdm import tqdm

QUIET = {"on": False}
_OPEN: list[tqdm] = []
COUNT_FORMAT = "{desc}: {n_fmt}  ({elapsed_s:.1f} s)"
FORMAT = "{desc} [{bar:30}] {percentage:5.1f} %  {n_fmt}/{total_fmt}  ETA {remaining_s:5.1f} s"


def bar(label: str, total: int | None) -> tqdm:
    """A bar of ``total`` steps labelled ``label`` (``update(n)``, ``close()``); ``None``:
    a count of steps whose number is not known ahead (a margin's bisection)."""
    b = tqdm(
        total=total,
        desc=label,
        file=sys.stderr,
        ascii=" #",
        bar_format=FORMAT if total is not None else COUNT_FORMAT,
        disable=QUIET["on"],
        leave=True,
        dynamic_ncols=False,
        mininterval=0.2,
    )
    _OPEN.append(b)
    return b


def callback(label: str):
    """``show(k, n)`` for the runner's and the sweep's ``progress`` hooks: ``k`` of ``n`` done."""
    state = {"bar": None}

    def show(k: int, n: int, *_):
        b = state["bar"]
        if b is None:
            b = state["bar"] = bar(label, n)
        b.update(k - b.n)
        if k >= n:
            close(b)

    return show


def close(b: tqdm) -> None:
    """End ``b`` (idempotent); a bar short of its total says where it ended."""
    if b in _OPEN:
        _OPEN.remove(b)
        if not b.disable and b.total and b.n < b.total:
            b.set_description_str(f"{b.desc} (ended at {100 * b.n / b.total:.0f} %)", refresh=False)
            b.total = b.n
            b.refresh()
        b.close()


def close_all() -> None:
    """End every bar left open (a run that ended early or failed)."""
    for b in list(_OPEN):
        close(b)


def over(items, label: str):
    """Iterate ``items`` (a sized sequence) with a bar."""
    items = list(items)
    b = bar(label, len(items))
    try:
        for it in items:
            yield it
            b.update(1)
    finally:
        close(b)
