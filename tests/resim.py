"""The thesis tests' numbers, re-simulated: a scenario run as shipped (the loop path
``auto`` picks), once per test process, so that a change of code moves what the ledger
and the bound claims are checked against. The golden records hold the same runs' values
for the data checks."""

from functools import cache


@cache
def metrics(name: str) -> dict:
    """``metric -> value`` of a fresh run of the shipped scenario ``name``."""
    from smc_mj.studies.golden import metrics_of

    m = metrics_of(name, [])
    if m.get("status") != "ok":
        raise AssertionError(f"{name}: the re-simulation ended {m.get('status')}: {m.get('reason')}")
    return m
