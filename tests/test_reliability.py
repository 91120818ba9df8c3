"""Runs and sweeps that never lose, mix or misreport results.

Each test is one row of the reliability table (issue 13), run as a user would:
through the ``smc-mj`` console script, checking the exit code, the one-line message
and what is left on disk.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_process import SMC_MJ, popen

IDEAL = ["--set", 'actuators="ideal"']  # unlimited input: a huge gain diverges
SHORT = ["--set", "duration=0.2", "--set", "metrics.window=[0.0,0.2]", "--set", "metrics.checks=[]"]


def cli(*args, env=None, **kw):
    cmd = [SMC_MJ] if SMC_MJ else [sys.executable, "-m", "smc_mj.cli"]
    return subprocess.run(
        [*cmd, *map(str, args)], capture_output=True, text=True, env={**os.environ, **(env or {})}, **kw
    )


BAR = re.compile(r"\[[# ]{30}\] ")


def one_line(res) -> str:
    """The single non-empty stderr line besides progress bars (asserting there is exactly
    one, and no traceback)."""
    lines = [ln for ln in res.stderr.splitlines() if ln.strip() and not BAR.search(ln)]
    assert "Traceback" not in res.stderr and len(lines) == 1, res.stderr
    return lines[0]


def _raise(name):
    raise ValueError(f"non-standard JSON constant {name}")


def strict_load(path: Path):
    """``json.loads`` that refuses NaN/Infinity (what a browser's JSON.parse does)."""
    return json.loads(Path(path).read_text(), parse_constant=_raise)


# ------------------------------------------------------------------ bad input: rc 2, nothing run


def test_row1_nan_in_x0_is_bad_input_naming_the_field(tmp_path):
    res = cli("run", "ch2_ude2_sin", "--set", "x0=[nan,0.0]", "--out", tmp_path / "r")
    assert res.returncode == 2
    line = one_line(res)
    assert "x0.0: Input should be a finite number" in line and "absl" not in res.stderr
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "window, match",
    [("[5.0,2.0]", r"must be \[t0, t1\] with 0 <= t0 < t1"), ("[50.0,60.0]", "after the run's last sample")],
)
def test_row2_metric_window_reversed_or_past_the_end_is_refused_before_the_run(tmp_path, window, match):
    import re

    res = cli("run", "ch2_ude2_sin", "--set", f"metrics.window={window}", "--out", tmp_path / "r")
    assert res.returncode == 2 and re.search(match, one_line(res))
    assert "metrics.window" in one_line(res) and not (tmp_path / "r").exists()


def test_a_window_that_an_early_ending_run_never_reaches_is_an_error_not_nan():
    import numpy as np

    from smc_mj.errors import ConfigError
    from smc_mj.harness import metrics
    from smc_mj.harness.runner import Record

    n = 10
    rec = Record(
        t=np.arange(n) * 0.1,
        x=np.zeros((n, 2)),
        x_dot=np.zeros((n, 2)),
        x_hat=np.zeros((n, 2)),
        y=np.zeros((n, 1)),
        u=np.zeros((n, 1)),
        sigma=np.zeros(n),
        e=np.zeros((n, 1)),
        e_hat=np.zeros(n),
        ref=np.zeros((n, 0)),
        qpos=np.zeros((n, 1)),
    )
    with pytest.raises(ConfigError, match=r"holds no sample of the run \(0..0.9 s\)"):
        metrics.compute(rec, window=(5.0, 6.0))


@pytest.mark.parametrize(
    "vary, match",
    [
        (
            "controller.kk=1,2",
            r"controller\.kk: unknown field \(did you mean 'k'\?\); valid: alpha, eps, inner, k,",
        ),
        (
            "controller.k=-1,2",
            r"--vary controller\.k=-1: .*controller\.k: Input should be greater than 0",
        ),
        ("controller.k=loguniform(-1,0.01)", r"loguniform\(a, b\) needs 0 < a < b, got \(-1, 0\.01\)"),
        ("controller.k=loguniform(0.02,0.01)", r"loguniform\(a, b\) needs 0 < a < b"),
        ("controller.k=uniform(2,1)", r"uniform\(a, b\) needs a < b"),
        ("controller.k=unifrm(1,2)", r"unknown distribution 'unifrm' \(did you mean 'uniform'\?\); valid: linspace"),
        ("controller.k=logspace(1,400,3)", r"logspace\(1, 400\) overflows"),
    ],
)
def test_rows3_to_5_every_sweep_point_is_validated_before_the_first_run(tmp_path, vary, match):
    import re

    res = cli("sweep", "ch2_ude1_sin_tau1ms", "--vary", vary, "--samples", "2", "--out", tmp_path / "s")
    assert res.returncode == 2
    assert re.search(match, one_line(res)), one_line(res)
    assert not (tmp_path / "s").exists()  # nothing ran, nothing written


# ------------------------------------------------------------------ sweeps: one definition per dir


def _sweep(out, *vary, extra=()):
    args = ["sweep", "ch2_ude1_sin_tau1ms", *SHORT, "--workers", "2", "--out", out]
    for v in vary:
        args += ["--vary", v]
    return cli(*args, *extra)


@pytest.mark.slow
def test_row6_a_sweep_dir_holds_one_sweep_resumed_only_with_the_same_definition(tmp_path):
    out = tmp_path / "s"
    first = _sweep(out, "controller.k=4.0,5.0")
    assert first.returncode == 0, first.stderr
    table = (out / "results.csv").read_text()
    other = _sweep(out, "controller.k=6.0,7.0,8.0")
    assert other.returncode == 2
    assert "holds another sweep" in one_line(other) and "--force" in one_line(other)
    assert (out / "results.csv").read_text() == table  # untouched
    same = _sweep(out, "controller.k=4.0,5.0")  # a resume: nothing left to run
    assert same.returncode == 0 and "2 runs: 2 ok" in same.stdout
    assert (out / "results.csv").read_text() == table
    forced = _sweep(out, "controller.k=6.0,7.0,8.0", extra=["--force"])
    assert forced.returncode == 0 and "3 runs: 3 ok" in forced.stdout
    meta = strict_load(out / "sweep.json")
    assert meta["points"] == 3 and len(meta["definition"]["run_ids"]) == 3
    from smc_mj.studies.sweep import read_table

    rows = read_table(out / "results.csv")
    assert sorted(json.loads(r["in:controller.k"]) for r in rows) == [6.0, 7.0, 8.0]
    for f in (out / "rows").glob("*.json"):
        strict_load(f)


def test_a_sweep_with_diverged_runs_exits_1_unless_failures_are_data(tmp_path):
    # ideal actuators: on msd.xml's +-100 N the huge gain only bangs, it does not diverge
    res = _sweep(tmp_path / "a", "controller.k=5.0,1e9", extra=IDEAL)
    assert res.returncode == 1 and "2 runs: 1 ok, 1 diverged, 0 failed" in res.stdout
    assert "1 of 2 runs diverged, failed or failed a check" in res.stderr
    res = _sweep(tmp_path / "b", "controller.k=5.0,1e9", extra=["--allow-failures", *IDEAL])
    assert res.returncode == 0 and "1 diverged" in res.stdout


@pytest.mark.slow
def test_row7_ctrl_c_stops_a_sweep_within_2_s_keeping_every_finished_run(tmp_path):
    out = tmp_path / "s"
    args = [
        "sweep",
        "ch2_ude1_sin_tau1ms",
        "--set",
        "duration=1.0",
        "--set",
        "metrics.window=[0.0,1.0]",
        "--vary",
        "controller.k=linspace(4.0,6.0,40)",
        "--workers",
        "2",
        "--out",
        out,
    ]
    proc = popen(*args)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list((out / "rows").glob("*.json"))) < 2:
        time.sleep(0.05)
    assert len(list((out / "rows").glob("*.json"))) >= 2, "the sweep never finished a run"
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: the whole group
    _, err = proc.communicate(timeout=30)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 130, err
    lines = [ln for ln in err.splitlines() if ln.strip() and not BAR.search(ln)]
    assert len(lines) == 1 and "Traceback" not in err, err
    kept = int(lines[0].split("interrupted: ")[1].split(" of ")[0])
    assert "of 40 runs kept in" in lines[0] and "run the same command again to resume" in lines[0]
    assert elapsed < 2.0, elapsed
    from smc_mj.studies.sweep import read_table

    assert kept >= 2 and len(read_table(out / "results.csv")) == kept
    res = cli(*args)  # resume: only the missing runs, each run once
    assert res.returncode == 0, res.stderr
    rows = read_table(out / "results.csv")
    assert len(rows) == 40 and len({r["run_id"] for r in rows}) == 40


# ------------------------------------------------------------------ output paths


def test_row8_an_out_that_is_a_file_or_unwritable_is_rc_2(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    res = cli("run", "ch2_ude2_sin", *SHORT, "--out", f)
    assert res.returncode == 2 and "is a file, not a directory" in one_line(res)
    res = cli("run", "ch2_ude2_sin", *SHORT, "--out", f / "sub")
    assert res.returncode == 2 and "is a file, not a directory" in one_line(res)
    res = cli("sweep", "ch2_ude1_sin_tau1ms", *SHORT, "--vary", "controller.k=4.0", "--out", f)
    assert res.returncode == 2 and "file" in one_line(res)
    res = cli("report", "renders", "--out", f / "r.html")
    assert res.returncode == 2


def test_row8_report_out_unwritable_and_row15_missing_dir(tmp_path):
    run = tmp_path / "run"
    assert cli("run", "ch2_ude2_sin", *SHORT, "--out", run).returncode == 0
    f = tmp_path / "file"
    f.write_text("x")
    res = cli("report", run, "--out", f / "report.html")
    assert res.returncode == 2 and "is a file, not a directory" in one_line(res)
    # unwritable even for root (CI runs as root, so chmod would not do): a path in /proc
    res = cli("report", run, "--out", "/proc/smc_mj_no_such_dir/report.html")
    assert res.returncode == 2 and "cannot create /proc/smc_mj_no_such_dir" in one_line(res)
    assert "choose a writable location" in one_line(res)


def test_row15_report_of_a_missing_directory_says_it_does_not_exist(tmp_path):
    res = cli("report", tmp_path / "nope", "--out", tmp_path / "r.html")
    assert res.returncode == 2 and "nope: no such directory" in one_line(res)


# ------------------------------------------------------------------ GL selection


def test_row9_bogus_mujoco_gl_names_the_valid_values_and_writes_the_numbers(tmp_path):
    res = cli("run", "ch2_ude2_sin", *SHORT, "--render", "--out", tmp_path / "r", env={"MUJOCO_GL": "bogus"})
    assert res.returncode == 0
    line = one_line(res)
    assert "render skipped" in line and "MUJOCO_GL='bogus' is not a backend; valid: egl, osmesa, glfw, disable" in line
    assert (tmp_path / "r" / "metrics.json").exists() and not (tmp_path / "r" / "video.mp4").exists()
    assert strict_load(tmp_path / "r" / "manifest.json")["render"].startswith("skipped")


def test_row10_osmesa_asked_for_renders_with_what_exists_and_says_so(tmp_path):
    """MUJOCO_GL=osmesa: where libOSMesa is missing (this machine and CI) the run falls back
    to EGL, says so in one line and the manifest records it; where OSMesa exists it is used
    with no note. Either way a video is written and the manifest names the backend."""
    import ctypes.util

    has_osmesa = ctypes.util.find_library("OSMesa") is not None
    res = cli(
        "run",
        "ch3_pendulum_ude1_dist",
        "--set",
        "duration=0.2",
        "--set",
        "metrics.window=[0.0,0.2]",
        "--set",
        "metrics.checks=[]",
        "--render",
        "--out",
        tmp_path / "r",
        env={"MUJOCO_GL": "osmesa"},
    )
    assert res.returncode == 0, res.stderr
    man = strict_load(tmp_path / "r" / "manifest.json")
    assert (tmp_path / "r" / "video.mp4").exists()
    if has_osmesa:
        assert man["gl_backend"] == "osmesa" and "gl_note" not in man
        assert not [ln for ln in res.stderr.splitlines() if ln.strip() and not BAR.search(ln)]
    else:
        assert "MUJOCO_GL=osmesa: libOSMesa not found; rendering with egl instead" in one_line(res)
        assert man["gl_backend"] == "egl" and "osmesa" in man["gl_note"]


def test_row10_fallback_logic_when_a_backend_library_is_missing(monkeypatch):
    from smc_mj.outputs import gl

    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.setattr(gl, "_available", lambda b: b != "osmesa")
    monkeypatch.setattr(gl, "NOTE", "")
    monkeypatch.setattr(gl, "BLOCKED", "")
    assert gl.choose_backend() == "egl" and "rendering with egl instead" in gl.NOTE
    assert os.environ["MUJOCO_GL"] == "egl"


def test_row11_glfw_without_a_display_names_the_real_cause(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MUJOCO_GL"] = "glfw"
    cmd = [SMC_MJ] if SMC_MJ else [sys.executable, "-m", "smc_mj.cli"]
    res = subprocess.run(
        [*cmd, "run", "ch2_ude2_sin", *SHORT, "--render", "--out", str(tmp_path / "r")],
        capture_output=True,
        text=True,
        env=env,
    )
    assert res.returncode == 0
    line = one_line(res)  # no GLFW warnings before it
    assert "DISPLAY is not set" in line and "unset MUJOCO_GL or export MUJOCO_GL=egl" in line
    assert "install Mesa" not in line and (tmp_path / "r" / "metrics.json").exists()


# ------------------------------------------------------------------ one run, one directory


@pytest.mark.slow
def test_row12_a_second_run_into_the_same_out_refuses_while_the_first_writes(tmp_path):
    out = tmp_path / "r"
    # the first run is stopped (SIGSTOP) while it writes, so the second meets it whatever
    # the machine's speed (a 60 s run raced and lost once the loop got faster), then resumed
    first = popen("run", "ch3_pendulum_ude1_dist", "--set", "metrics.checks=[]", "--out", out)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list(tmp_path.glob(".r.tmp-*")) and first.poll() is None:
        time.sleep(0.005)  # the first run holds the lock once its temporary dir exists
    os.killpg(first.pid, signal.SIGSTOP)
    try:
        assert list(tmp_path.glob(".r.tmp-*")), "the first run never started writing"
        second = cli("run", "ch2_ude2_sin", *SHORT, "--out", out)
    finally:
        os.killpg(first.pid, signal.SIGCONT)
    _, err = first.communicate(timeout=120)
    assert first.returncode == 0, err
    assert second.returncode == 2
    assert "another smc-mj process is writing there" in one_line(second)
    assert strict_load(out / "metrics.json")["scenario"] == "ch3_pendulum_ude1_dist"


def test_row13_a_run_dir_holds_one_runs_outputs_nothing_stale(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    (out / "video.mp4").write_bytes(b"stale")  # left by an earlier run with --render
    (out / "notes.txt").write_text("stale")
    assert cli("run", "ch2_ude2_sin", *SHORT, "--out", out).returncode == 0
    names = {p.name for p in out.iterdir()}
    assert "video.mp4" not in names and "notes.txt" not in names
    assert {"metrics.json", "manifest.json", "trajectory.npz", "states.png"} <= names
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".r.tmp-") or ".old-" in p.name]


def test_row14_a_diverged_run_records_status_time_and_joint_and_the_report_shows_it(tmp_path):
    out = tmp_path / "r"
    res = cli("run", "ch2_ude2_sin", "--set", "controller.k=1e9", *IDEAL, "--out", out)
    assert res.returncode == 1
    assert "plant diverged at t = 0.0003 s in joint 'x'" in one_line(res) and "absl" not in res.stderr
    m = strict_load(out / "metrics.json")
    assert m["status"] == "diverged" and m["diverged"]["joint"] == "x"
    assert m["diverged"]["time"] == pytest.approx(3e-4)
    assert strict_load(out / "manifest.json")["status"] == "diverged"
    import numpy as np

    t = np.load(out / "trajectory.npz", allow_pickle=False)["t"]
    assert len(t) == 3 and (out / "states.png").exists()  # the samples up to the divergence
    rep = tmp_path / "report.html"
    assert cli("report", out, "--out", rep).returncode == 0
    page = rep.read_text()
    assert "[diverged]" in page and "diverged at t = 0.0003 s in joint x" in page and "states.png" in page


def test_metrics_and_manifest_are_strict_json_without_nan(tmp_path):
    out = tmp_path / "r"
    assert cli("run", "ch2_ude2_sin", *SHORT, "--out", out).returncode == 0
    m = strict_load(out / "metrics.json")
    assert "rms_tracking" not in m["metrics"]  # does not apply: omitted, not NaN or null
    assert None not in m["metrics"].values()
    assert m["metrics"]["rms_sigma"] > 0 and m["status"] == "ok"
    assert m["units"]["rms_sigma"] == "m/s" and m["units"]["rms_u"] == "N"  # sigma = 4 x + x'
    assert set(m["units"]) == set(m["metrics"])
    strict_load(out / "manifest.json")


def test_exit_codes_are_documented_in_help():
    res = cli("--help")
    assert res.returncode == 0
    for code in (
        "0    ok",
        "1    a check failed or a plant diverged",
        "2    bad input or environment",
        "130  interrupted",
    ):
        assert code in res.stdout


# ------------------------------------------------------------------ kill -9 at random moments


def _table_is_whole(out: Path) -> set:
    """results.csv (when present) parses, has one header and complete rows; the run ids."""
    from smc_mj.studies.sweep import read_table

    ids = set()
    if (out / "results.csv").exists():
        rows = read_table(out / "results.csv")
        for r in rows:
            assert r["status"] in ("ok", "diverged", "failed") and None not in r.values(), r
        ids = {r["run_id"] for r in rows}
        assert len(ids) == len(rows)
    for f in (out / "rows").glob("*.json") if (out / "rows").exists() else ():
        strict_load(f)
    return ids


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume_keeps_every_run_exactly_once(tmp_path):
    import numpy as np

    rng = np.random.default_rng(13)
    # enough runs that on a fast host (a run 0.1 s, start-up 3 s) the sweep outlasts the
    # kills: the test needs kills landing mid-sweep, not a sweep done before the next kill
    POINTS = 120
    out = tmp_path / "s"
    args = [
        "sweep",
        "ch2_ude1_sin_tau1ms",
        "--set",
        "duration=0.3",
        "--set",
        "metrics.window=[0.0,0.3]",
        "--set",
        "metrics.checks=[]",
        "--vary",
        f"controller.k=linspace(4.0,6.0,{POINTS})",
        "--workers",
        "2",
        "--out",
        out,
    ]
    kills = 0
    for _ in range(20):
        proc = popen(*args)
        try:
            proc.wait(timeout=float(rng.uniform(0.3, 5.0)))
            break  # it finished before the kill
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, mid-whatever
            proc.communicate()
            kills += 1
        _table_is_whole(out)
    assert kills >= 5
    res = cli(*args)
    assert res.returncode == 0, res.stderr
    from smc_mj.studies.sweep import read_table

    rows = read_table(out / "results.csv")
    assert len(rows) == POINTS and len({r["run_id"] for r in rows}) == POINTS
    assert sorted(json.loads(r["in:controller.k"]) for r in rows) == sorted(np.linspace(4, 6, POINTS).tolist())


@pytest.mark.slow
def test_sigkill_of_a_run_leaves_the_old_complete_dir_or_none(tmp_path):
    import numpy as np

    rng = np.random.default_rng(7)
    out = tmp_path / "r"
    args = [
        "run",
        "ch2_ude2_sin",
        "--set",
        "duration=0.5",
        "--set",
        "metrics.window=[0.0,0.5]",
        "--set",
        "metrics.checks=[]",
        "--out",
        out,
    ]
    complete = 0
    for i in range(8):
        proc = popen(*args, "--seed", str(i))
        try:
            proc.wait(timeout=float(rng.uniform(0.5, 6.0)))
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
        if out.exists():  # never half-written: every file there, each whole
            names = {p.name for p in out.iterdir()}
            assert {"metrics.json", "manifest.json", "trajectory.npz", "states.png"} <= names, names
            strict_load(out / "metrics.json")
            np.load(out / "trajectory.npz", allow_pickle=False)["x"]
            complete += 1
    assert cli(*args).returncode == 0 and (out / "metrics.json").exists()


def test_a_batched_sweep_reports_only_the_runs_that_diverge(tmp_path):
    """One simulation of a mujoco.batch chunk diverging must not mark its batch-mates."""
    out = tmp_path / "s"
    res = cli(
        "sweep",
        "ch2_ude1_sin_tau1ms",
        *SHORT,
        "--vary",
        "x0=[1.0,0.0],[1e30,0.0],[0.5,0.0]",
        "--batch",
        "3",
        "--workers",
        "1",
        "--allow-failures",
        "--out",
        out,
    )
    assert res.returncode == 0, res.stderr
    from smc_mj.studies.sweep import read_table

    status = {r["in:x0"]: r["status"] for r in read_table(out / "results.csv")}
    assert status == {"[1.0, 0.0]": "ok", "[1e+30, 0.0]": "diverged", "[0.5, 0.0]": "ok"}, status


def test_ctrl_c_during_a_run_keeps_the_previous_run_dir_whole(tmp_path):
    out = tmp_path / "r"
    assert cli("run", "ch2_ude2_sin", *SHORT, "--out", out).returncode == 0
    before = strict_load(out / "metrics.json")
    # a long run (about half a minute here), so that the interrupt lands in it even when
    # this test process is descheduled on a loaded machine; it ends at the interrupt
    proc = popen("run", "ch3_pendulum_ude1_dist", "--set", "duration=60.0", "--out", out)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list(tmp_path.glob(".r.tmp-*")):
        time.sleep(0.02)
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err[-3000:]
    lines = [ln for ln in err.splitlines() if ln.strip() and not BAR.search(ln)]
    assert lines == ["smc-mj: interrupted; nothing was written to the run's output"], err
    assert strict_load(out / "metrics.json") == before  # the old run, whole
    assert not list(tmp_path.glob(".r.tmp-*"))


@pytest.mark.parametrize("mask", [0o022, 0o077])
def test_outputs_get_the_permissions_of_the_users_umask_not_mkstemps(tmp_path, mask):
    """A run directory, its files and a video are renamed into place from temporary files
    (mkdtemp 0o700, mkstemp 0o600): they must be readable as a plain mkdir/open would make
    them, by the group and others under umask 022, by the user alone under 077."""
    from smc_mj.atomic import RunDir, temp_beside, write_json

    old = os.umask(mask)
    try:
        rd = RunDir(tmp_path / "r")
        with rd as tmp:
            write_json(tmp / "metrics.json", {"a": 1})
            fd, part = temp_beside(tmp / "video.mp4", suffix=".mp4")
            os.close(fd)
            os.replace(part, tmp / "video.mp4")
            rd.commit()
        out = tmp_path / "r"
        assert out.is_dir()
        assert out.stat().st_mode & 0o777 == 0o777 & ~mask
        assert (out / "metrics.json").stat().st_mode & 0o777 == 0o666 & ~mask
        assert (out / "video.mp4").stat().st_mode & 0o777 == 0o666 & ~mask
    finally:
        os.umask(old)


def test_a_ctrl_c_a_library_turned_into_its_own_error_is_still_an_interrupt(monkeypatch, capsys):
    """An error raised while handling a KeyboardInterrupt (a library's cleanup that fails, or
    one that wraps it) exits as the interrupt, 130 with its line, not as an internal error."""
    from smc_mj import cli

    def wrapped(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise RuntimeError("a library's own error") from None

    def plain_bug(args):
        raise RuntimeError("a bug")

    real = cli.build_parser

    class Parser:
        def __init__(self, func):
            self.args = real().parse_args(["list"])
            self.args.func = func

        def parse_args(self, argv):
            return self.args

    for func, rc in ((wrapped, 130), (plain_bug, cli.INTERNAL_ERROR)):
        monkeypatch.setattr(cli, "build_parser", lambda func=func: Parser(func))
        assert cli.main(["list"]) == rc
        err = capsys.readouterr().err
        assert ("interrupted" in err) == (rc == 130)
