"""The L2 bound of the observer-based SMC + EID loop (smc_mj/control/l2_bound.py) on real runs,
and what it says of Tables 5.2-5.3: the thesis' yaw-rate and output-estimation columns
cannot hold together for the stated design (the ledger's reason for those cells)."""

import math

import numpy as np
import pytest
from resim import metrics as resimulated

from smc_mj.control.l2_bound import injection_gain, l2_bound, tracking_factor
from smc_mj.errors import ConfigError
from smc_mj.harness.runner import run_closed_loop
from smc_mj.scenario import build, load_scenario
from smc_mj.studies import ledger
from smc_mj.studies.reproduce import thesis_tables

TABLES = thesis_tables()
CH5 = ("table_5_2", "table_5_3")
YAW, OUT, BETA = "yaw_rate_error_e-3", "output_estimation_error_e-3", "beta_error_e-3"


def _run(name, overrides=()):
    spec, path = load_scenario(name, overrides=overrides)
    b = build(spec, where=str(path))
    return b, run_closed_loop(b.plant, b.controller, **b.run_kwargs)


def _golden(name):
    """The metrics of a fresh run of ``name`` (tests/resim.py), not its stored record."""
    return resimulated(name)


def _cells(column):
    return [c for c in ledger.load()[0] if c.table in CH5 and c.column == column]


@pytest.mark.parametrize(
    ("name", "tight"), [("ch5_steering_dlc_case1_mu0p3", 0.92), ("ch5_steering_slc_case4_do2", 0.87)]
)
def test_the_bound_holds_on_the_steering_runs_and_is_tight(name, tight):
    b, rec = _run(name)
    r = l2_bound(b.controller, rec)
    assert r.sigma_hat <= r.sigma_hat_bound and r.tracking <= r.tracking_bound
    # tight: the runs sit at 0.88 and 0.93 of it, so a bound built on a k_l 8 % (14 %) too
    # large fails
    assert r.sigma_hat > tight * r.sigma_hat_bound
    assert r.tracking > 0.9 * r.tracking_bound
    # the tracking error is the run's rms_tracking metric (the same signal, the same window)
    assert r.tracking == pytest.approx(_golden(name)["rms_tracking"], rel=1e-6)


def test_the_bound_holds_with_a_modified_surface_and_refuses_a_clipped_input():
    b, rec = _run("ch4_abs_case1_nominal")
    with pytest.raises(ConfigError, match="clipped"):
        l2_bound(b.controller, rec)  # the first 5 ms are at the brake's limit
    r = l2_bound(b.controller, rec, window=(0.5, float(rec.t[-1])))
    assert r.sigma_hat <= r.sigma_hat_bound < 1.25 * r.sigma_hat
    assert r.tracking <= r.tracking_bound
    assert injection_gain(b.controller) == pytest.approx([2932.0])  # S L / k_l: w = 262.2, k_l = 10


def _gain(design_mu=0.3174):
    b = build(load_scenario("ch5_steering_dlc_case1_mu0p3", overrides=[f"vehicle.design_mu={design_mu}"])[0])
    return injection_gain(b.controller)


def _ay_needed(g, table, row):
    """Read as the yaw-rate output alone, the a_y channel's estimation error [m/s^2] the
    thesis' row needs for its yaw-rate error: (e - (1 + |g_r|) y~) / |g_ay|."""
    e, y = (ledger.thesis_value(TABLES, table, row, col) for col in (YAW, OUT))
    return (e - (1 + abs(g[1])) * y) / abs(g[0])


def test_the_thesis_rows_exceed_what_the_stated_design_allows():
    """The ledger's numbers for the yaw-rate and output-error cells of Tables 5.2-5.3."""
    g = _gain()
    assert g == pytest.approx([-0.0076591, 1.977645], rel=1e-5)
    factors = [tracking_factor(_gain(mu)) for mu in (0.2, 0.3174, 0.5, 1.0)]
    assert max(factors) == pytest.approx(2.985, abs=1e-3) and min(factors) == pytest.approx(2.933, abs=1e-3)
    ratios, needs = [], []
    for table in CH5:
        for row in (r[1] for r in TABLES[table]["rows"]):
            e, y = (ledger.thesis_value(TABLES, table, row, col) for col in (YAW, OUT))
            ratios.append(e / y)
            needs.append(_ay_needed(g, table, row))
    assert min(ratios) > max(factors)  # read as both outputs, no row can hold
    assert min(ratios) == pytest.approx(5.48, abs=0.01) and max(ratios) == pytest.approx(72.96, abs=0.01)
    assert min(needs) == pytest.approx(0.101, abs=1e-3) and max(needs) == pytest.approx(2.882, abs=1e-3)
    # ours: the a_y channel's estimation error is RMS(|y - y_hat|)^2 - RMS(last)^2
    for c in _cells(OUT):
        m = _golden(c.scenario)
        ours_ay = math.sqrt(m["rms_y_tilde"] ** 2 - m["rms_y_tilde_last"] ** 2)
        need = _ay_needed(g, c.table, c.row)
        assert ours_ay < need / 3, (c.table, c.row, ours_ay, need)
        assert 0.0026 < ours_ay < 0.17, (c.row, ours_ay)


def test_the_side_slip_column_is_linear_in_the_unstated_manoeuvre_amplitude():
    """The DLC mu = 0.3 side-slip cell: 1.18x the fitted amplitude brings every side-slip
    cell within 2x (the ledger's reason)."""
    name = "ch5_steering_dlc_case1_mu0p3"
    amplitude = load_scenario(name)[0].vehicle.manoeuvre.amplitude
    _, rec = _run(name, [f"vehicle.manoeuvre.amplitude={1.18 * amplitude}"])
    beta = float(np.sqrt(np.mean(np.square(rec.x[:, 0]))))  # beta_d = 0, the whole run
    base = _golden(name)["rms_x1_error"]
    assert beta / base == pytest.approx(1.18, rel=2e-3)
    thesis = ledger.thesis_value(TABLES, "table_5_2", "mu=0.3", BETA)
    assert base / thesis < 0.5 < beta / thesis  # outside 2x at the fitted amplitude, inside here
    scaled = [
        1.18 * _golden(c.scenario)[c.metric] / ledger.thesis_value(TABLES, c.table, c.row, c.column)
        for c in _cells(BETA)
        if c.row != "2nd order filter"  # case 4: explained by its own reason
    ]
    assert len(scaled) == 12 and 0.5 < min(scaled) and max(scaled) < 2.0, scaled
