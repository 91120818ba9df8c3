"""Outputs any tool loads: the per-sample record as Parquet or CSV beside
trajectory.npz, the sweep table as Parquet beside results.csv (pyarrow), equal to
the npz / CSV number for number."""

import csv

import numpy as np
import pyarrow.parquet as pq
import pytest

from smc_mj.cli import main

SHORT = ["--set", "duration=0.2", "--set", "metrics.window=[0.0,0.2]", "--set", "metrics.checks=[]"]


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_the_record_as_a_table_equals_the_npz(tmp_path, fmt):
    out = tmp_path / "r"
    assert main(["run", "ch3_pendulum_ude1_dist", *SHORT, "--format", fmt, "--out", str(out)]) == 0
    npz = np.load(out / "trajectory.npz", allow_pickle=False)
    if fmt == "parquet":
        cols = {k: np.asarray(v) for k, v in pq.read_table(out / "trajectory.parquet").to_pydict().items()}
    else:
        with open(out / "trajectory.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        cols = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    assert len(cols["t"]) == 400
    np.testing.assert_array_equal(cols["t"], npz["t"])
    np.testing.assert_array_equal(cols["x.angle"], npz["x"][:, 0])
    np.testing.assert_array_equal(cols["x_hat.rate"], npz["x_hat"][:, 1])
    np.testing.assert_array_equal(cols["u.0"], npz["u"][:, 0])
    np.testing.assert_array_equal(cols["dist_d"], npz["dist_d"])
    assert {"sigma", "e_hat", "u_demand.0", "y.0", "qpos.1"} <= set(cols)


def test_the_sweep_table_as_parquet_is_typed(tmp_path):
    out = tmp_path / "s"
    assert (
        main(
            [
                "sweep",
                "ch2_ude1_sin_tau1ms",
                "--vary",
                "controller.k=4.0,5.0",
                *SHORT,
                "--workers",
                "1",
                "--format",
                "parquet",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    t = pq.read_table(out / "results.parquet")
    assert t.num_rows == 2 and str(t.schema.field("rms_sigma").type) == "double"
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert t.column("rms_sigma").to_pylist() == [float(r["rms_sigma"]) for r in rows]
    assert t.column("status").to_pylist() == ["ok", "ok"]
