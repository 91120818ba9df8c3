"""smc-mj fit: the batched ch. 2 evaluation, the seeded search, the CLI."""

import json
from dataclasses import asdict

import numpy as np
import pytest

from smc_mj.cli import main
from smc_mj.studies import fit, reproduce
from smc_mj.studies.reproduce import Ch2Settings

SHORT = dict(duration=1.5, period=1e-3)


def test_the_cells_are_the_13_distinct_cells_of_tables_2_1_to_2_3():
    cells = fit.ch2_cells()
    assert len(cells) == 13
    assert cells[0] == ("table_2_1", "0.02", "rms_sigma_sinusoidal", 0.0004524)
    assert cells[-1] == ("table_2_3", "ude2", "rms_sigma", 6.475e-05)


def test_a_batch_of_settings_gives_each_settings_own_run_bit_for_bit():
    a = Ch2Settings(window_start=1.0)
    b = Ch2Settings(
        rho=35.0, alpha=4.0, sin_amplitude=3.0, sin_frequency=0.7, saw_amplitude=0.5, saw_period=0.6, window_start=0.8
    )
    both = fit.ch2_values([a, b], **SHORT)
    assert np.array_equal(both[0], fit.ch2_values([a], **SHORT)[0])
    assert np.array_equal(both[1], fit.ch2_values([b], **SHORT)[0])
    assert not np.allclose(both[0], both[1], rtol=0.1)  # the settings do act


def test_batched_settings_reproduce_the_validate_numbers():
    """The shipped settings through the fit's batched path give ch2_tables' sat run."""
    rec = reproduce.run("sat", eps=0.2, duration=3.0)
    rep = reproduce.run("sat", eps=np.full(4, 0.2), settings=[reproduce.SHIPPED] * 2, duration=3.0)
    np.testing.assert_array_equal(reproduce.rms_sigma(rep), np.tile(reproduce.rms_sigma(rec), 2))


def test_the_residual_is_the_rms_log10_ratio():
    th = np.array([1.0, 10.0])
    assert fit.residual(np.array([[10.0, 1.0]]), th)[0] == pytest.approx(1.0)
    assert fit.residual(np.array([[2.0, 20.0]]), th)[0] == pytest.approx(np.log10(2.0))
    assert fit.residual(np.array([[np.nan, 10.0]]), th)[0] == np.inf


def _synthetic(target_rho):
    th = np.array([c[3] for c in fit.ch2_cells()])

    def evaluate(settings):  # every cell off by rho / target: the optimum is rho = target
        return np.array([th * (s.rho / target_rho) for s in settings])

    return evaluate


def test_the_search_finds_a_known_optimum_and_is_seeded():
    r1 = fit.fit_ch2(trials=96, batch=32, seed=3, evaluate=_synthetic(37.0))
    assert r1.best["rho"] == pytest.approx(37.0, rel=0.15) and r1.residual < 0.06
    assert r1.residual < r1.shipped_residual == pytest.approx(np.log10(37.0 / 20.0))
    r2 = fit.fit_ch2(trials=96, batch=32, seed=3, evaluate=_synthetic(37.0))
    assert r2.best == r1.best and r2.residual == r1.residual
    assert r1.consistent and r1.outside() == []


def test_the_shipped_set_is_the_first_trial_so_the_fit_never_does_worse():
    r = fit.fit_ch2(trials=4, batch=4, seed=0, evaluate=_synthetic(20.0))  # shipped rho = 20
    assert r.best == asdict(reproduce.SHIPPED) and r.residual == 0.0


def test_the_cli_fit_prints_the_table_and_writes_json(tmp_path, capsys, monkeypatch):
    real = fit.fit_ch2
    monkeypatch.setattr(fit, "fit_ch2", lambda **kw: real(**{**kw, "evaluate": _synthetic(150.0)}))
    out = tmp_path / "fit.json"
    assert main(["fit", "table_2", "--trials", "16", "--batch", "8", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Tables 2.1-2.3 together: 16 trials" in text and "objective: shipped 0.875" in text
    d = json.loads(out.read_text())
    assert len(d["cells"]) == 13 and d["shipped"]["rho"] == 20.0 and d["trials"] == 16


def test_the_cli_fit_refuses_bad_input(capsys):
    assert main(["fit", "table_9"]) == 2
    assert "fit: unknown table 'table_9'; valid: table_2" in capsys.readouterr().err
    assert main(["fit", "table_2", "--trials", "0"]) == 2
    assert "must be >= 1" in capsys.readouterr().err


def test_the_abs_fit_runs_each_mass_case_once_per_candidate_and_skips_sigma():
    """Table 4.3: 24 cells from six runs per candidate; the sigma column (ours is
    S (x_hat - x_d), another definition) is reported but not fitted."""
    cells = fit.ledger_cells("table_4_3")
    thesis = {(c[0][1], c[2]): c[0][3] for c in cells}
    jobs_seen = []

    def evaluate(jobs):  # the fitted cells agree when alpha = 25; sigma is far off always
        jobs_seen.extend(jobs)
        out = []
        for scen, overrides in jobs:
            alpha = float(next(o for o in overrides if o.startswith("controller.alpha=")).split("=")[1])
            row = next(c[0][1] for c in cells if c[1] == scen)
            out.append(
                {m: thesis[(row, m)] * (alpha / 25.0) for m in ("rms_x1_error", "rms_u", "rms_y_tilde")}
                | {"rms_sigma": 100.0}
            )
        return out

    r = fit.fit_abs(trials=24, batch=8, seed=1, evaluate=evaluate)
    assert len(jobs_seen) == 24 * 6 and len({j[0] for j in jobs_seen}) == 6
    assert sum(r.fitted) == 18 and r.cells[0][0] == "table_4_3"
    assert r.best["alpha"] == pytest.approx(25.0, rel=0.3) and r.consistent  # sigma not counted
    alpha = fit.ABS_SHIPPED["alpha"]  # the shipped set, the first trial
    assert r.shipped_residual == pytest.approx(abs(np.log10(25.0 / alpha)))
    first = jobs_seen[0][1]
    w = fit.ABS_SHIPPED["surface_weight"]
    assert f"controller.S=[{w!r}, 1.0]" in first and f"reference.value={0.2 * w!r}" in first


@pytest.mark.slow
def test_no_setting_grows_the_sinusoidal_columns_as_the_thesis_does():
    """The evidence behind the ledger's ch. 2 verdicts: a real (short) search improves
    on the shipped settings, yet at its best, as at the shipped set, the sinusoidal
    columns grow at most ~10x per decade of eps or tau (the layer's bound) where the
    thesis' grow 80.6x and 88.1x, so no set brings a whole column within 2x."""
    r = fit.fit_ch2(trials=64, batch=32, seed=0, workers=2)
    assert r.residual < r.shipped_residual - 0.2
    thesis = fit.ch2_growth([c[3] for c in r.cells])
    assert thesis["table_2_1"][0] == pytest.approx(80.59, rel=1e-3)
    assert thesis["table_2_2"][0] == pytest.approx(88.11, rel=1e-3)
    for values in (r.values, r.shipped_values):
        g = fit.ch2_growth(values)
        assert max(g["table_2_1"] + g["table_2_2"]) < 10.5, g
    # each sinusoidal column spans two decades: the thesis' grows 1159x (2.1) and 2569x
    # (2.2) over them, ours at most ~100x, so at least one cell of each stays outside 2x
    out = set(r.outside())
    assert not r.consistent and out & {0, 2, 4} and out & {6, 8, 10}, out


def test_per_run_design_parameters_are_validated():
    from smc_mj.control.controllers.switching import BoundaryLayer
    from smc_mj.control.surfaces import LinearSurface, ModifiedSurface
    from smc_mj.errors import ConfigError

    layer = BoundaryLayer(rho=np.array([1.0, 2.0]), eps=0.1)
    u, inside = layer(np.array([0.05, 0.5]), np.zeros(2))
    assert inside.tolist() == [True, False] and u[1] == -2.0  # rho of run 2 outside
    with pytest.raises(ConfigError, match="rho: must be finite numbers > 0, one per run"):
        BoundaryLayer(rho=np.array([1.0, -1.0]), eps=0.1)
    base = LinearSurface([4.0, 1.0], np.zeros((2, 2)), [0.0, 1.0])
    with pytest.raises(ConfigError, match="alpha: must be > 0"):
        ModifiedSurface(base, np.array([1.0, 0.0]))


def test_the_steering_fit_runs_the_fourteen_cases_per_candidate_and_picks_a_choice():
    """Tables 5.2-5.3: 56 cells from fourteen runs per candidate; the u column is
    reported, not fitted; the reference's adhesion is a choice the search makes (here
    the synthetic tables agree only on the road adhesion at amplitude 0.05 rad)."""
    cells = fit.ledger_cells("table_5_2") + fit.ledger_cells("table_5_3")
    thesis = {(c[1], c[2]): c[0][3] for c in cells}
    jobs_seen = []

    def evaluate(jobs):
        jobs_seen.extend(jobs)
        out = []
        for scen, overrides in jobs:
            opt = dict(o.split("=", 1) for o in overrides)
            scale = float(opt["vehicle.manoeuvre.amplitude"]) / 0.05
            off = 1.0 if opt["vehicle.reference_adhesion"] == '"road"' else 4.0  # beta only
            out.append(
                {m: thesis[(scen, m)] * scale * (off if m == "rms_x1_error" else 1.0) for s, m in thesis if s == scen}
            )
        return out

    r = fit.fit_ch5(trials=32, batch=8, seed=2, evaluate=evaluate)
    # a candidate whose double lane change would not end a second before its 14 s run is
    # not run
    runs = [dict(o.split("=", 1) for o in j[1]) for j in jobs_seen[::14]]
    assert all(
        1.0 + 2 * float(o["vehicle.manoeuvre.period"]) + float(o["vehicle.manoeuvre.hold"]) <= 13.0 for o in runs
    )
    assert 16 <= len(runs) < 32 and len(jobs_seen) == 14 * len(runs)
    assert len({j[0] for j in jobs_seen}) == 14
    assert r.table == "table_5" and len(r.cells) == 56 and sum(r.fitted) == 42
    assert r.best["reference_adhesion"] == "road"
    assert r.best["amplitude"] == pytest.approx(0.05, rel=0.25) and r.consistent
    # the shipped set is the first trial of its choices' study: amplitude 0.0887, road
    assert r.shipped_residual == pytest.approx(abs(np.log10(0.0887 / 0.05)))
    shipped = fit.ch5_overrides(fit.CH5_SHIPPED)
    assert any(j[1] == shipped for j in jobs_seen) and 'vehicle.reference_adhesion="road"' in shipped
