"""Robustness sweeps: expansion, recording of diverged runs, resume, dask, report."""

import json

import numpy as np
import pytest

from smc_mj.cli import main
from smc_mj.errors import ConfigError
from smc_mj.studies import sweep
from smc_mj.studies.runs import sweep_worker

BASE = ["--set", "duration=0.6", "--set", "metrics.window=[0.2,0.6]"]


def test_parse_and_expand():
    g = sweep.parse_vary("controller.k=4.0,5.0,6.0")
    assert g.kind == "grid" and g.values == (4.0, 5.0, 6.0)
    assert sweep.parse_vary("a.b=linspace(0,1,5)").values == (0.0, 0.25, 0.5, 0.75, 1.0)
    assert sweep.parse_vary("x0=[1.0,0.0],[0.5,0.0]").values == ([1.0, 0.0], [0.5, 0.0])
    u = sweep.parse_vary("controller.ude.tau=uniform(0.001,0.01)")
    pts = sweep.expand([g, u], samples=4, seed=3)
    assert len(pts) == 12 and all(0.001 <= p["controller.ude.tau"] <= 0.01 for p in pts)
    assert pts == sweep.expand([g, u], samples=4, seed=3)  # seeded
    assert pts != sweep.expand([g, u], samples=4, seed=4)
    assert len({sweep.run_id(p) for p in pts}) == 12
    with pytest.raises(ConfigError, match="linspace takes 3 arguments"):
        sweep.parse_vary("k=linspace(0,1)")
    with pytest.raises(ConfigError, match="write FIELD=SPEC"):
        sweep.parse_vary("k")


def test_sweep_records_divergence_goes_on_and_resumes(tmp_path, capsys):
    out = tmp_path / "sw"
    args = [
        "sweep",
        "ch2_ude1_sin_tau1ms",
        "--vary",
        "controller.k=2.0,5.0,1e9",
        "--workers",
        "2",
        "--out",
        str(out),
        *BASE,
        "--set",
        'actuators="ideal"',
    ]
    assert main(args) == 1  # a diverged run: the sweep says so in its exit code
    rows = sweep.read_table(out / "results.csv")
    assert [r["status"] for r in rows] == ["ok", "ok", "diverged"]
    assert "diverged at t = " in rows[2]["reason"]
    assert float(rows[0]["rms_sigma"]) > float(rows[1]["rms_sigma"])  # a larger k: smaller sigma
    # an interrupted sweep resumes: drop the last run's row, rerun, only that run is redone
    (out / "rows" / f"{rows[2]['run_id']}.json").unlink()
    capsys.readouterr()
    assert main([*args, "--allow-failures"]) == 0
    err = capsys.readouterr().err
    assert "3/3" in err
    rows2 = sweep.read_table(out / "results.csv")
    assert [r["run_id"] for r in rows2] == [r["run_id"] for r in rows]
    assert rows2[0] == rows[0]  # finished runs were not redone
    # the same point gives the same numbers (seeded, bit-identical runs)
    again = sweep_worker("ch2_ude1_sin_tau1ms", BASE[1::2] + ["controller.k=2.0"], None)
    assert repr(again["rms_sigma"]) == rows[0]["rms_sigma"]


def test_sweep_report_draws_robustness_plots(tmp_path):
    out = tmp_path / "sw"
    assert (
        main(
            [
                "sweep",
                "ch2_ude1_sin_tau1ms",
                "--vary",
                "controller.ude.tau=loguniform(0.0005,0.005)",
                "--samples",
                "4",
                "--workers",
                "2",
                "--out",
                str(out),
                *BASE,
                "--set",
                'metrics.checks=["rms_sigma < 1e-3"]',
                "--allow-failures",
            ]
        )
        == 0
    )
    page = tmp_path / "r.html"
    assert main(["report", str(out), "--out", str(page)]) == 0
    assert (out / "sweep_controller_ude_tau.png").exists()
    assert "4 runs: 4 ok" in page.read_text()
    units = json.loads((out / "units.json").read_text())  # the plots' axes: rms_sigma [m/s]
    assert units["rms_sigma"] == "m/s" and units["rms_u"] == "N"


def test_dask_backend_on_a_local_cluster(tmp_path):
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        out = tmp_path / "dask"
        assert (
            main(
                [
                    "sweep",
                    "ch2_ude1_sin_tau1ms",
                    "--vary",
                    "controller.k=3.0,5.0",
                    "--backend",
                    "dask",
                    "--scheduler",
                    cluster.scheduler_address,
                    "--out",
                    str(out),
                    *BASE,
                ]
            )
            == 0
        )
    local = tmp_path / "local"
    assert (
        main(
            [
                "sweep",
                "ch2_ude1_sin_tau1ms",
                "--vary",
                "controller.k=3.0,5.0",
                "--workers",
                "1",
                "--out",
                str(local),
                *BASE,
            ]
        )
        == 0
    )
    a, b = sweep.read_table(out / "results.csv"), sweep.read_table(local / "results.csv")
    assert [r["rms_sigma"] for r in a] == [r["rms_sigma"] for r in b]  # same numbers either way
    assert np.isfinite(float(a[0]["rms_sigma"]))


def test_batches_are_shared_out_so_every_worker_gets_a_chunk():
    """32 runs with --batch 32 on 2 workers are 2 chunks of 16 (not one chunk on one
    core); --batch 4 makes 8 chunks of 4; without a batch, a task per run."""
    jobs = [("s", [f"seed={i}"], None, {"seed": i}) for i in range(32)]
    calls = sweep._calls(jobs, "one", "many", "s", 32, 2)
    assert [len(pts) for _, pts in calls] == [16, 16] and calls[0][0][0] == "many"
    assert [len(pts) for _, pts in sweep._calls(jobs, "one", "many", "s", 4, 2)] == [4] * 8
    single = sweep._calls(jobs, "one", "many", "s", 0, 2)
    assert len(single) == 32 and single[0][0] == ("one", "s", ["seed=0"], None)


def test_dask_backend_honours_batch_with_one_blas_thread(tmp_path):
    """--batch on a two-worker Dask cluster: the runs go out as mujoco.batch chunks (each
    under one BLAS thread) and give the process pool's numbers."""
    from distributed import LocalCluster
    from threadpoolctl import threadpool_info

    seen = []
    assert sweep._one_blas_thread(lambda: seen.extend(p["num_threads"] for p in threadpool_info())) is None
    assert seen and set(seen) == {1}
    common = [
        "--vary",
        "perturbations.0.scale=1.0,1.5",
        "--vary",
        "x0=[0.2,0.0],[0.1,0.0]",
        "--set",
        "duration=0.3",
        "--set",
        "metrics.window=[0.1,0.3]",
        "--set",
        "metrics.checks=[]",
        "--set",
        'metrics.bounds="report"',
    ]
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        assert (
            main(
                [
                    "sweep",
                    "ch3_pendulum_ude1_dist",
                    "--batch",
                    "4",
                    "--backend",
                    "dask",
                    "--scheduler",
                    cluster.scheduler_address,
                    "--out",
                    str(tmp_path / "d"),
                    *common,
                ]
            )
            == 0
        )
    assert (
        main(
            ["sweep", "ch3_pendulum_ude1_dist", "--batch", "0", "--workers", "1", "--out", str(tmp_path / "p"), *common]
        )
        == 0
    )
    a = sweep.read_table(tmp_path / "d" / "results.csv")
    b = sweep.read_table(tmp_path / "p" / "results.csv")
    assert [r["run_id"] for r in a] == [r["run_id"] for r in b] and len(a) == 4
    for ra, rb in zip(a, b, strict=True):
        assert float(ra["rms_tracking"]) == pytest.approx(float(rb["rms_tracking"]), rel=1e-9)


def test_batched_sweep_on_mujoco_batch_matches_the_process_pool(tmp_path):
    common = [
        "--vary",
        "perturbations.0.scale=1.0,1.5,2.0",
        "--vary",
        "x0=[0.2,0.0],[0.1,0.0]",
        "--set",
        "duration=0.6",
        "--set",
        "metrics.window=[0.2,0.6]",
        "--set",
        "metrics.checks=[]",
        "--set",
        'metrics.bounds="report"',
    ]  # the scenario's 6 s checks do not apply to 0.6 s
    assert main(["sweep", "ch3_pendulum_ude1_dist", "--batch", "6", "--out", str(tmp_path / "b"), *common]) == 0
    assert main(["sweep", "ch3_pendulum_ude1_dist", "--workers", "2", "--out", str(tmp_path / "p"), *common]) == 0
    a = sweep.read_table(tmp_path / "b" / "results.csv")
    b = sweep.read_table(tmp_path / "p" / "results.csv")
    assert [r["run_id"] for r in a] == [r["run_id"] for r in b] and len(a) == 6
    for ra, rb in zip(a, b, strict=True):
        for key in ("rms_sigma", "rms_tracking", "ub_e_tilde", "rms_u"):
            assert float(ra[key]) == pytest.approx(float(rb[key]), rel=1e-9)
    # the sweep sees the pole mass: from x0 = [0.2, 0] the observer-controller's
    # model-following error falls with it (5.57e-2, 1.20e-2, 1.06e-2 for scale 1.0, 1.5,
    # 2.0 over [0.2, 0.6] s; measured)
    rt = [float(a[i]["rms_tracking"]) for i in (0, 2, 4)]
    assert rt[0] > 4 * rt[1] and rt[1] > 1.1 * rt[2]
    assert rt[0] == pytest.approx(5.5721e-2, rel=1e-3)


def test_batch_refuses_runs_that_differ_in_the_controller(tmp_path):
    with pytest.raises(ConfigError, match="field 'controller' differs between runs"):
        from smc_mj.studies.runs import sweep_batch_worker

        sweep_batch_worker("ch2_ude1_sin_tau1ms", [["controller.k=4.0"], ["controller.k=5.0"]], [None, None])


def test_a_batch_the_compiled_loop_covers_runs_each_on_it(monkeypatch):
    """--batch asked of a scenario the compiled loop takes: each run of the chunk goes on
    it in turn (not mujoco.batch's numpy loop), each row the run alone's, to the bit."""
    from smc_mj.harness import runner
    from smc_mj.studies.runs import sweep_batch_worker

    monkeypatch.setenv("SMC_MJ_COMPILED", "1")
    base = ["duration=0.6", "metrics.window=[0.2,0.6]"]
    overrides = [[*base, f"perturbations.0.scale={s!r}"] for s in (1.0, 1.5)]
    alone = [sweep_worker("ch3_pendulum_ude1_dist", o, None) for o in overrides]

    def no_batch(*a, **k):
        raise AssertionError("mujoco.batch's loop ran")

    monkeypatch.setattr(runner, "run_batched", no_batch)
    rows = sweep_batch_worker("ch3_pendulum_ude1_dist", overrides, [None, None])
    assert repr(rows) == repr(alone) and all(r["status"] == "ok" for r in rows)  # nan == nan too
    assert rows[0]["rms_tracking"] != rows[1]["rms_tracking"]  # the two runs are two runs
    monkeypatch.setenv("SMC_MJ_COMPILED", "0")  # the reference path: the batch is batched
    with pytest.raises(AssertionError, match="mujoco.batch's loop ran"):
        sweep_batch_worker("ch3_pendulum_ude1_dist", overrides, [None, None])


def test_set_reaches_into_lists():
    from smc_mj.scenario import load_scenario

    spec, _ = load_scenario("ch3_pendulum_ude1", overrides=["perturbations.0.scale=2.0"])
    assert spec.perturbations[0].scale == 2.0
    with pytest.raises(ConfigError, match="'3' is not an index of a list of 1 entries"):
        load_scenario("ch3_pendulum_ude1", overrides=["perturbations.3.scale=2.0"])


@pytest.mark.parametrize(
    "vary, mode, batched",
    [
        ("perturbations.0.scale=1.0,1.5", "0", True),
        ("controller.k=4.0,5.0", "0", False),
        # the compiled loop takes these runs: one per process beats mujoco.batch's numpy loop
        ("perturbations.0.scale=1.0,1.5", "1", False),
    ],
)
def test_default_batches_runs_of_one_model_and_pools_the_rest(monkeypatch, tmp_path, vary, mode, batched):
    from smc_mj.harness import compiled

    monkeypatch.setenv(compiled.ENV, mode)
    seen = {}

    def fake_run_sweep(worker, scenario, points, **kw):
        seen.update(kw)
        out = kw["out"]
        out.mkdir(parents=True, exist_ok=True)
        (out / "results.csv").write_text("run_id,status,checks_passed\nx,ok,True\n")
        return out / "results.csv"

    monkeypatch.setattr(sweep, "run_sweep", fake_run_sweep)
    assert main(["sweep", "ch3_pendulum_ude1_dist", "--vary", vary, "--workers", "2", "--out", str(tmp_path)]) == 0
    assert (seen["batch"] > 0) is batched


def test_an_explicit_batch_still_fills_every_worker(tmp_path, monkeypatch):
    """--batch 32 over 32 runs on 2 workers makes 2 chunks of 16, not one chunk on one
    core; a batch smaller than the share keeps its size."""
    seen = []

    def fake_pool(calls, workers, record, *, batched, pool=None):
        seen.append((workers, [len(points) for _, points in calls]))
        for _, points in calls:
            for p in points:
                record(p, {"status": "ok", "reason": ""})

    monkeypatch.setattr(sweep, "_local_pool", fake_pool)
    points = sweep.expand(
        [sweep.parse_vary("controller.k=" + ",".join(str(3.0 + i) for i in range(32)))], samples=1, seed=0
    )
    for batch, want in ((32, [16, 16]), (8, [8, 8, 8, 8]), (5, [5] * 6 + [2])):
        out = tmp_path / f"b{batch}"
        sweep.run_sweep(None, "ch2_ude1_sin_tau1ms", points, out=out, workers=2, batch=batch, batch_worker=object())
        assert seen[-1] == (2, want), (batch, seen[-1])


@pytest.mark.parametrize(
    ("scenario", "vary", "values"),
    [
        ("ch3_pendulum_ude1_dist", "perturbations.0.scale={!r}", (1.0, 1.3, 1.6)),  # a joint force, pole masses
        ("mm_cartpole_eid", "x0=[0.0,{!r},0.0,0.0]", (0.0, 0.02, 0.04)),  # a wrench following the pole, sensors
    ],
)
def test_a_batch_writes_its_runs_force_channels_at_once_to_the_bit(monkeypatch, scenario, vary, values):
    """The batch's joint and wrench channels written for all runs in one go give, to the
    bit, the records of the same batch written run by run (what apply_forces does)."""
    from smc_mj.harness import backends
    from smc_mj.scenario import build, load_scenario
    from smc_mj.studies.runs import batched_records

    def batch(vectorised: bool):
        if not vectorised:
            monkeypatch.setattr(backends._BatchForces, "of", classmethod(lambda cls, dists: None))
        specs = [
            load_scenario(scenario, overrides=["duration=0.3", "metrics.window=[0.1,0.3]", vary.format(v)])[0]
            for v in values
        ]
        builts = [build(sp, batch=len(specs)) for sp in specs]
        made = []
        real_of = backends._BatchForces.of.__func__

        def spy(cls, dists):
            made.append(real_of(cls, dists))
            return made[-1]

        if vectorised:
            monkeypatch.setattr(backends._BatchForces, "of", classmethod(spy))
        recs = batched_records(builts, specs)
        monkeypatch.undo()
        if vectorised:
            assert made and made[0] is not None  # the batch did take the all-runs writer
        return [r.arrays() for r in recs]

    fast, slow = batch(True), batch(False)
    for a, b in zip(fast, slow, strict=True):
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    d = [k for k in fast[0] if k.startswith("dist")]
    assert d and np.abs(fast[0][d[0]]).max() > 0  # the channel acted
    assert not np.array_equal(fast[0]["x"], fast[2]["x"])  # and the runs differ


def test_a_batch_takes_the_linear_ground_truth_of_all_its_runs_at_once():
    """LinearTruth.rows (the batch's e = B^+ (x' - A x - B u), every run at once) is the
    single-run call row by row, to rounding (one matrix product against B matrix-vector
    products)."""
    from smc_mj.harness.runner import LinearTruth

    rng = np.random.default_rng(7)
    A, Bm = rng.standard_normal((3, 3)), rng.standard_normal((3, 1))
    truth = LinearTruth(A, Bm)
    X, XD, U = rng.standard_normal((5, 3)), rng.standard_normal((5, 3)), rng.standard_normal((5, 1))
    rows = truth.rows(X, XD, U)
    assert rows.shape == (5, 1)
    np.testing.assert_allclose(rows, [truth(X[i], XD[i], U[i]) for i in range(5)], rtol=1e-13, atol=1e-15)


def _blas_threads() -> int:
    from threadpoolctl import threadpool_info

    return max((p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"), default=1)


def test_pool_workers_run_one_blas_thread_even_when_forked_from_a_loaded_parent():
    """A forked worker inherits the parent's BLAS pools (numpy is loaded before the pool
    starts), which the environment variables cannot reach; each worker still has one
    thread (its idle ones spun on the other worker's core: 0.23-0.34 s runs of 0.19 s)."""
    import os

    from smc_mj.studies.sweep import worker_pool

    pool = worker_pool(2)
    try:
        counts = {pool.submit(_blas_threads).result() for _ in range(4)}
    finally:
        pool.shutdown()
    assert counts == {1}
    if (os.cpu_count() or 1) > 1:  # the parent's own pools are untouched (more than one thread)
        assert _blas_threads() > 1
