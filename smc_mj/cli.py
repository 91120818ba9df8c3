"""The ``smc-mj`` command line.

Exit codes: 0 ok, 1 a check failed or a plant diverged, 2 bad input (one line,
no traceback).
"""

from __future__ import annotations

import argparse
import sys

from smc_mj.errors import SmcMjError


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.4g}"


def cmd_validate(args) -> int:
    """Reproduce Tables 2.1-2.3 on the analytic plant (2.49), thesis numbers beside ours."""
    from smc_mj import reproduce

    res = reproduce.ch2_tables()
    heads = {"table_2_1": "Table 2.1  sat, RMS sigma vs eps",
             "table_2_2": "Table 2.2  first-order UDE, RMS sigma vs tau [s]",
             "table_2_3": "Table 2.3  eps = 0.02, tau = 1 ms, sinusoidal"}
    for key, title in heads.items():
        print(title)
        print(f"  {'':>8} {'ours sin':>10} {'ours saw':>10} {'thesis sin':>11} {'thesis saw':>11}")
        for label, a, b, c, d in res[key]:
            print(f"  {label!s:>8} {_fmt(a):>10} {_fmt(b):>10} {_fmt(c):>11} {_fmt(d):>11}")
    ok = res["orderings_hold"]
    print("orderings of Tables 2.1-2.3:", "reproduced" if ok else "NOT reproduced")
    return 0 if ok else 1


def cmd_check_models(args) -> int:
    """MJCF models against the thesis' analytic models, as a pass/fail table."""
    from smc_mj.crosscheck import run_checks

    rows = run_checks()
    print(f"{'model':<16} {'check':<40} {'error':>10} {'tolerance':>10}  result")
    for r in rows:
        print(f"{r.model:<16} {r.check:<40} {r.error:>10.3g} {r.tolerance:>10.3g}  "
              f"{'pass' if r.ok else 'FAIL'}")
    failed = sum(not r.ok for r in rows)
    print(f"{len(rows) - failed} passed, {failed} failed")
    return 1 if failed else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smc-mj", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("validate", help="reproduce the thesis' chapter 2 tables and check orderings")
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser("check-models", help="cross-check every MJCF model against its analytic model")
    p.set_defaults(func=cmd_check_models)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except SmcMjError as err:
        print(f"smc-mj: {err}", file=sys.stderr)
        return err.exit_code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
