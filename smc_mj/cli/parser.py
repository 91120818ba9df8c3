"""The command line's parser: every command's arguments, one-line errors (exit 2) and the exit
codes."""

from __future__ import annotations

import argparse
import sys

from smc_mj.cli.bench_command import cmd_bench
from smc_mj.cli.checks import cmd_check_models, cmd_fit, cmd_validate
from smc_mj.cli.run import cmd_list, cmd_run
from smc_mj.cli.study import (
    SAMPLER_CHOICES,
    cmd_compare,
    cmd_golden,
    cmd_init,
    cmd_margin,
    cmd_report,
    cmd_sweep,
    cmd_tune,
)


def _backend_args(p: argparse.ArgumentParser) -> None:
    """Where the runs of a sweep, a margin search or a tuning go (:func:`smc_mj.studies.sweep.dispatch`)."""
    p.add_argument("--workers", type=int, default=0, help="processes (default: all cores)")
    p.add_argument("--backend", choices=("local", "dask"), default="local")
    p.add_argument("--scheduler", help="dask scheduler address, e.g. tcp://127.0.0.1:8786")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="smc-mj",
        description=DESCRIPTION,
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from importlib import metadata

    parser.add_argument("--version", action="version", version=f"smc-mj {metadata.version('smc_mj')}")
    parser.add_argument(
        "-q", "--quiet", action="store_true", help="no progress bars (for CI logs); results and errors still print"
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser(
        "validate",
        help="reproduce the thesis' chapter 2 tables and check orderings",
        epilog="example:\n  " + "smc-mj validate --periods 1e-3,1e-4,1e-5",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--periods",
        metavar="T1,T2,...",
        help="also Table 2.3's laws at these control periods [s] (the UDE2 result scales with T)",
    )
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser(
        "fit",
        help="recover the thesis' unstated settings from its tables",
        epilog="example:\n  smc-mj fit table_2 --trials 256 --out renders/fit.json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "table",
        help="table_2 (Tables 2.1-2.3 together, analytic plant), "
        "table_4_3 or table_4 (Tables 4.3-4.4: the ABS rig in MuJoCo), "
        "table_5 (Tables 5.2-5.3: the vehicle in MuJoCo)",
    )
    p.add_argument(
        "--trials", type=int, default=None, help="candidates to simulate (default 256 for table_2, 48 for the others)"
    )
    p.add_argument("--batch", type=int, default=None, help="candidates per round, simulated together (default 64, 8)")
    p.add_argument("--seed", type=int, default=0, help="the search's seed (default 0)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    p.add_argument("--out", help="also write the result as JSON")
    p.set_defaults(func=cmd_fit)
    p = sub.add_parser(
        "check-models",
        help="cross-check every MJCF model against its analytic model",
        epilog="example:\n  " + "smc-mj check-models",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.set_defaults(func=cmd_check_models)
    p = sub.add_parser(
        "list",
        help="the scenarios and models",
        epilog="example:\n  " + "smc-mj list",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.set_defaults(func=cmd_list)
    p = sub.add_parser(
        "run",
        help="run one scenario",
        epilog="example:\n  " + "smc-mj run ch3_pendulum_ude2_dist --render\n"
        "  smc-mj run ch2_ude2_sin --set controller.ude.tau=0.01 --seed 3 --out renders/tau10ms\n"
        "  smc-mj run ./mine.toml --format parquet",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario", help="a scenario name under scenarios/ or a TOML path")
    p.add_argument(
        "--format",
        choices=("parquet", "csv"),
        default=None,
        help="also write the per-sample record as trajectory.parquet or .csv",
    )
    p.add_argument(
        "--set", action="append", metavar="FIELD=VALUE", help="override a dotted scenario field (value in TOML syntax)"
    )
    p.add_argument("--out", help="output directory (default renders/<scenario>/)")
    p.add_argument("--render", action="store_true", help="also write an off-screen mp4")
    p.add_argument(
        "--render-quality",
        choices=("draft", "report"),
        default="draft",
        help="draft (default: no shadows, reflection or anti-aliasing, coarser round geoms, a faster "
        "encoder; 75-125 frames/s for a video end to end here) or report (all of them; 13-42 frames/s)",
    )
    p.add_argument("--seed", type=int, help="override the scenario's seed")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser(
        "golden",
        help="check (or --update) the golden metrics of the scenarios",
        epilog="example:\n  "
        + "smc-mj golden ch2_ude2_sin\n  smc-mj golden --fast\n  smc-mj golden --update ch4_abs_case1_nominal",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "scenarios",
        nargs="*",
        help="scenario names, files or directories (default: [tool.smc-mj] scenarios of the nearest "
        "pyproject.toml, else every shipped scenario)",
    )
    p.add_argument(
        "--golden-dir",
        metavar="DIR",
        help="where the golden records are (default: [tool.smc-mj] golden_dir, else tests/golden/)",
    )
    p.add_argument(
        "--update",
        action="store_true",
        help="measure the bands again (every tunable field +-10 %%) and rewrite the golden records "
        "(tests/golden/, or --golden-dir; review the diff)",
    )
    p.add_argument(
        "--set", action="append", metavar="FIELD=VALUE", help="override a field in every scenario (to probe the bands)"
    )
    p.add_argument(
        "--fast", action="store_true", help="the shortened cases of the default test run (tests/golden/fast/)"
    )
    p.add_argument(
        "--no-margins",
        action="store_true",
        help="skip the declared margins ([[margins]]: a search each); --update keeps the recorded ones",
    )
    p.add_argument("--workers", type=int, default=0, help="processes (default: all cores)")
    p.set_defaults(func=cmd_golden)
    p = sub.add_parser(
        "sweep",
        help="grid or Monte-Carlo robustness sweep of one scenario",
        epilog="example:\n  " + "smc-mj sweep ch2_ude1_sin_tau1ms --vary controller.k=2,5,8 --out renders/sweep\n"
        '  smc-mj sweep ch3_pendulum_ude1_dist --vary "perturbations.0.scale=uniform(1.0,2.0)" --samples 32 --out '
        "renders/mass",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario")
    p.add_argument(
        "--vary",
        action="append",
        required=True,
        metavar="FIELD=SPEC",
        help="values a,b,c | linspace(a,b,n) | logspace(a,b,n) | uniform(a,b) | loguniform(a,b) | normal(mu,sd)",
    )
    p.add_argument("--samples", type=int, default=1, help="draws per grid point for random fields")
    p.add_argument("--seed", type=int, default=0, help="seed of the Monte-Carlo draws")
    _backend_args(p)
    p.add_argument("--trajectories", action="store_true", help="also keep every run's trajectory")
    p.add_argument(
        "--format",
        choices=("parquet", "csv"),
        default=None,
        help="also write the table as results.parquet (results.csv is always written)",
    )
    p.add_argument("--set", action="append", metavar="FIELD=VALUE", help="override a field in every run of the sweep")
    p.add_argument(
        "--batch",
        type=int,
        default=None,
        metavar="N",
        help="runs advanced together on mujoco.batch per process (at most N; the "
        "runs are split so that every worker, or every Dask thread, gets a "
        "chunk; default: when the varied fields are only perturbations, x0, "
        "disturbances, seed or measurement, the runs split evenly over the "
        "workers; otherwise, and with 0, one run per process)",
    )
    p.add_argument(
        "--out",
        required=True,
        help="the sweep directory (an interrupted sweep resumes when the same command is run again)",
    )
    p.add_argument("--force", action="store_true", help="discard what --out holds when it is another sweep")
    p.add_argument(
        "--allow-failures",
        action="store_true",
        help="exit 0 although runs diverged or failed their checks (they are data)",
    )
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser(
        "margin",
        help="how far fields may move before a criterion fails",
        epilog="example:\n"
        "  smc-mj margin ch3_pendulum_ude2_dist --vary perturbations.0.scale=1.0,4.0 --out renders/margin\n"
        "  smc-mj margin mm_cartpole_eid --vary disturbances.0.signal.amplitude=0,1 --criterion 'rms_tracking < "
        "0.01' --out renders/mm\n"
        "  smc-mj margin ch6_ecp220_T10ms_order1 --vary control_period=0.01,0.1 --vary controller.k=0.5,8 --out "
        "renders/region",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario")
    p.add_argument(
        "--vary",
        action="append",
        required=True,
        metavar="FIELD[=LO,HI]",
        help="a field and the range searched (default: a tenth to ten times its "
        "value); the search goes from the scenario's value to each end beyond "
        "it; twice: the two-field safe region",
    )
    p.add_argument(
        "--criterion",
        action="append",
        metavar="CHECK",
        help="what a safe run satisfies: 'metric < value' (<, <=, >, >=), a "
        "truth-valued metric (within_limits), 'checks' (the scenario's own, the "
        "default) or 'diverged' (only divergence fails); repeat to require all",
    )
    p.add_argument(
        "--tol",
        type=float,
        default=0.01,
        help="the final bracket's width as a fraction of the margin (two fields: of each axis' range)",
    )
    p.add_argument(
        "--coarse", type=int, default=8, help="bracketing points per direction (two fields: grid points per axis)"
    )
    p.add_argument("--set", action="append", metavar="FIELD=VALUE", help="override a field in every run")
    _backend_args(p)
    p.add_argument("--out", required=True, help="the directory for margin.json and margin.png")
    p.set_defaults(func=cmd_margin)
    p = sub.add_parser(
        "tune",
        help="robust gain tuning: the worst case of a metric over a sample, minimised",
        epilog="example:\n"
        "  smc-mj tune ch2_ude1_sin_tau1ms --param controller.k=1,50 --param controller.ude.tau=2e-4,1e-2 "
        "--objective rms_sigma --robust 'perturbations.0.value=uniform(1,5)' --samples 8 --trials 40 --out "
        "renders/tune",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario")
    p.add_argument(
        "--param",
        action="append",
        required=True,
        metavar="FIELD=LO,HI",
        help="a tuned field and its range (log scale when LO > 0 and HI/LO >= 10; a "
        "list field such as controller.observer.poles is tuned by a factor)",
    )
    p.add_argument("--objective", required=True, metavar="METRIC", help="the metric minimised")
    p.add_argument(
        "--robust",
        action="append",
        metavar="FIELD=SPEC",
        help="the robust sample, as sweep --vary (uniform(a,b), normal(mu,sd), a,b,c...)",
    )
    p.add_argument("--samples", type=int, default=1, help="draws of the random --robust fields")
    p.add_argument(
        "--percentile",
        type=float,
        default=None,
        help="minimise this percentile of the sample instead of its worst case",
    )
    p.add_argument("--trials", type=int, default=40, help="complete trials (a resumed study continues to this many)")
    p.add_argument("--sampler", choices=SAMPLER_CHOICES, default="tpe", help="optuna's sampler")
    p.add_argument("--seed", type=int, default=0, help="seeds the robust sample and the sampler")
    p.add_argument(
        "--set",
        action="append",
        metavar="FIELD=VALUE",
        help="override a field in every run (the start may be deliberately poor)",
    )
    _backend_args(p)
    p.add_argument(
        "--out",
        required=True,
        help="the study directory (study.db resumes an interrupted tuning when the same command is run again)",
    )
    p.add_argument("--force", action="store_true", help="discard what --out holds when it is another tuning")
    p.set_defaults(func=cmd_tune)
    p = sub.add_parser(
        "init",
        help="a starter project: a scenario on your MJCF, its golden bands, pytest configured",
        epilog="example:\n  smc-mj init my_suite && cd my_suite && pytest",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("dir", help="the directory to write (new or empty)")
    p.add_argument("--force", action="store_true", help="write into a directory that is not empty")
    p.add_argument("--workers", type=int, default=0, help="processes for the golden runs (default: all cores)")
    p.set_defaults(func=cmd_init)
    p = sub.add_parser(
        "bench",
        help="closed-loop and render throughput as ratios (one run)",
        epilog="example:\n  " + "smc-mj bench --steps 20000",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--steps", type=int, default=20000, help="physics steps per timing")
    p.add_argument(
        "--sweep-duration",
        type=float,
        default=None,
        help="simulated seconds of each run in the batch and sweep timings (default: the scenario's own, 6 s)",
    )
    p.add_argument(
        "--models",
        default="",
        help="comma-separated models whose closed-loop rows and renders to time (default: every shipped model; "
        "the breakdown, the other tools, batches and sweeps are timed whatever this names)",
    )
    p.add_argument("--out", default="renders/bench.json", help="the JSON file to write")
    p.set_defaults(func=cmd_bench)
    p = sub.add_parser(
        "compare",
        help="the thesis' designs beside super-twisting, ADRC and LQR on the same plants",
        epilog="example:\n  smc-mj compare --out renders/compare\n"
        "  smc-mj compare mm_cartpole_eid --margins --out renders/compare_cartpole",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "scenarios",
        nargs="*",
        help="thesis scenarios (with their shipped baselines) or baseline scenarios (with the "
        "scenario they extend); default: every shipped group",
    )
    p.add_argument(
        "--margins", action="store_true", help="also measure the thesis scenario's declared plant margins for every row"
    )
    p.add_argument("--workers", type=int, default=0, help="processes (default: all cores)")
    p.add_argument("--out", default="renders/compare", help="the directory for compare.json, compare.md and the plots")
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser(
        "report",
        help="one HTML page for run directories",
        epilog="example:\n  "
        + "smc-mj report renders/ch3_pendulum_ude2_dist renders/ch3_pendulum_ude2_dist_analytic --out "
        "renders/report.html",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("dirs", nargs="+", help="run directories written by smc-mj run")
    p.add_argument("--out", default="renders/report.html", help="the HTML file to write")
    p.set_defaults(func=cmd_report)
    return parser


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message):
        print(f"smc-mj: {message}", file=sys.stderr)
        raise SystemExit(2)


DESCRIPTION = "The ``smc-mj`` command line."  # the first line of smc_mj.cli's docstring

EXIT_CODES = """exit codes:
  0    ok
  1    a check failed or a plant diverged (sweep: any run failed a check, diverged or
       failed, with the counts; --allow-failures makes them data; margin: the scenario
       itself fails the criterion; golden: a metric out of its band or a margin shrank)
  2    bad input or environment (one line naming the file, the field and the fix)
  3    a bug in smc_mj: one line saying so, then the traceback to report
  130  interrupted (Ctrl-C); what was kept is printed"""
