"""Theorem-bound verdicts with three values (smc_mj/harness/verdicts.py): a run inside the
theorem's assumptions *holds*, one built outside them is *not applicable* naming the
assumption, and a bound computation broken on purpose turns a holding run into
*violated*, which fails the run (exit 1) unless ``[metrics] bounds = "report"``."""

import contextlib
import io
import json

import pytest

from smc_mj.cli import main
from smc_mj.harness.runner import run_analytic, run_closed_loop
from smc_mj.scenario import build, judged, load_scenario

CH2 = ["duration=3.0", "metrics.window=[2.0,3.0]"]


def _verdict(name, *overrides):
    spec, path = load_scenario(name, overrides=list(overrides))
    b = build(spec, where=str(path))
    rec = (run_analytic if b.analytic else run_closed_loop)(b.plant, b.controller, **b.run_kwargs)
    return judged(b, rec)[1]


def _run(tmp_path, name, *overrides):
    err, out = io.StringIO(), io.StringIO()
    argv = ["-q", "run", name, "--out", str(tmp_path / "r"), *[a for o in overrides for a in ("--set", o)]]
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), json.loads((tmp_path / "r" / "metrics.json").read_text())


def test_the_ude_bound_holds_inside_its_assumptions_and_a_halved_bound_is_violated(tmp_path, monkeypatch):
    """(2.47)-(2.48) on the ch. 2 example: holds; the same run judged against half the
    bound (a factor broken on purpose) is violated and fails the run with exit 1."""
    assert _verdict("ch2_ude1_sin_tau1ms", *CH2).verdict == "holds"
    from smc_mj.control import design

    real = design.ude_bounds
    monkeypatch.setattr(design, "ude_bounds", lambda *a: tuple(0.5 * v for v in real(*a)))
    rc, out, rec = _run(tmp_path, "ch2_ude1_sin_tau1ms", *CH2)
    assert rc == 1 and rec["bound"]["verdict"] == "violated" and rec["status"] == "check failed"
    assert "VIOLATED" in out and "theorem bound (2.47)-(2.48)  FAIL" in out
    failed = [c for c in rec["checks"] if not c["passed"]]
    assert [c["check"] for c in failed] == ["theorem bound (2.47)-(2.48)"] and failed[0]["value"] > 1.9
    # reported, not enforced: shown, and the run passes
    rc, out, rec = _run(tmp_path, "ch2_ude1_sin_tau1ms", *CH2, 'metrics.bounds="report"')
    assert rc == 0 and rec["bound"]["verdict"] == "violated" and 'bounds = "report"' in out


def test_a_mismatched_disturbance_makes_the_ude_bound_not_applicable_naming_assumption_2_1():
    v = _verdict("mm_cartpole_ude")
    assert v.verdict == "not applicable"
    assert v.reasons == (
        "Assumption 2.1 does not hold: disturbance tip_force enters outside the input's range (mismatched)",
    )


def test_a_window_inside_the_initial_transient_is_not_applicable_with_its_decay_time():
    """Fig. 2.3's literal start: e~(0) = e(0) is 2.2x the bound, and the window starts at
    t = 0, before ln(2.22) / (1/tau - |sb|/2) = 0.8 ms have passed."""
    v = _verdict("ch2_fig2_3_plain_surface")
    assert v.verdict == "not applicable" and len(v.reasons) == 1
    assert "the window starts at t = 0 s, before the initial |e~|" in v.reasons[0]
    assert "ln(2.22) / 999.5/s = 0.000796 s" in v.reasons[0]
    # the same start judged after the transient: the bound speaks (and holds)
    assert _verdict("ch2_fig2_3_plain_surface", "metrics.window=[0.01,1.0]").verdict == "holds"


def test_an_e_with_jumps_is_judged_away_from_them_and_the_bound_speaks_there():
    """The sawtooth's returns are jumps of e (no derivative: Assumption 2.3); the bound is
    judged ``settle`` after each, where it holds."""
    spec, path = load_scenario("ch2_ude1_saw_tau10ms", overrides=["duration=3.0", "metrics.window=[2.0,3.0]"])
    b = build(spec, where=str(path))
    rec = (run_analytic if b.analytic else run_closed_loop)(b.plant, b.controller, **b.run_kwargs)
    m, verdict = judged(b, rec)
    assert m["e_jumps"] >= 1 and verdict.verdict == "holds"


def test_the_eid_bound_holds_and_a_broken_gain_is_violated(monkeypatch):
    """(4.61) for the SMC + EID on the mismatched cart-pole, judged against d_e: holds
    (|d_e - d_e_hat| at 0.89 of its bound); the error system's L1 gains taken a hundred
    times too small (a unit slip) turn the same run violated."""
    short = ["duration=5.0", "metrics.window=[3.0,5.0]"]
    assert _verdict("mm_cartpole_eid", *short).verdict == "holds"
    from smc_mj.control import design

    real = design.error_system_gains

    def shrunk(*a, **kw):
        return {out: {ch: 0.01 * g for ch, g in gains.items()} for out, gains in real(*a, **kw).items()}

    monkeypatch.setattr(design, "error_system_gains", shrunk)
    assert _verdict("mm_cartpole_eid", *short).verdict == "violated"


def test_the_model_following_bound_holds_and_the_main_jobs_violation_is_shown(tmp_path):
    """(3.78) on the pendulum with the first-order UDE observer: holds. The main job's
    second-order case is violated (its sampled loop lags the model as T^2, beyond the
    continuous-time bound: docs/concepts.md; reported): shown in the console and
    metrics.json, and it fails the run once enforced."""
    assert _verdict("ch3_pendulum_ude1_dist").verdict == "holds"
    rc, out, rec = _run(tmp_path, "ch3_pendulum_ude2_dist")
    assert rc == 0 and rec["bound"]["verdict"] == "violated" and "VIOLATED" in out
    rc, _, rec = _run(tmp_path, "ch3_pendulum_ude2_dist", 'metrics.bounds="enforce"')
    assert rc == 1 and rec["status"] == "check failed"


def test_the_composite_bound_does_not_rest_on_the_eids_existence():
    """The ECP 220 delta design runs outside Assumption 6.4.3 (an invariant zero): the EID
    estimate is then not the equivalent input, but (6.66)'s error-system bound needs only
    a stable error system, and it holds."""
    spec, path = load_scenario("ch6_ecp220_T10ms_order1")
    b = build(spec, where=str(path))
    assert [v.assumption for v in b.violations] == ["6.4.3"]
    assert _verdict("ch6_ecp220_T10ms_order1").verdict == "holds"


def test_the_delta_bound_broken_on_purpose_is_violated(monkeypatch):
    """(6.66) with (6.55) summed over the delta-domain error system: the gains halved (a
    dropped factor 2) turn the holding ECP 220 run violated."""
    from smc_mj.control import design

    real = design.error_system_gains

    def halved(*a, **kw):
        return {out: {ch: 0.5 * g for ch, g in gains.items()} for out, gains in real(*a, **kw).items()}

    monkeypatch.setattr(design, "error_system_gains", halved)
    assert _verdict("ch6_ecp220_T10ms_order1").verdict == "violated"


@pytest.mark.parametrize("name", ["ch2_ude1_sin_tau1ms", "ch3_pendulum_ude1_dist"])
def test_a_holding_verdict_passes_the_run_and_is_in_the_record(tmp_path, name):
    rc, out, rec = _run(tmp_path, name)
    assert rc == 0 and rec["bound"]["verdict"] == "holds" and rec["bound"]["reasons"] == []
    assert any(c["check"].startswith("theorem bound") and c["passed"] for c in rec["checks"])


def _shipped_verdict(name):
    spec, _ = load_scenario(name)
    v = _verdict(name)
    return name, (None if v is None else v.verdict), spec.metrics.bounds


@pytest.mark.slow  # every shipped scenario once (about 4 min on 2 cores)
def test_every_shipped_violation_opts_out_and_every_opt_out_is_still_violated():
    """No shipped scenario hides a violated bound under [ok]: the violated ones are exactly
    those that say bounds = "report" (each with its cause in its file and in
    docs/concepts.md), and none of those has come to hold (a stale opt-out)."""
    from concurrent.futures import ProcessPoolExecutor

    from smc_mj.shipped import scenarios_dir

    names = sorted(p.stem for p in scenarios_dir().glob("*.toml") if not p.stem.startswith("_"))
    with ProcessPoolExecutor(max_workers=2) as pool:
        rows = list(pool.map(_shipped_verdict, names))
    violated = {n for n, v, _ in rows if v == "violated"}
    opted = {n for n, v, mode in rows if mode == "report" and v is not None}  # a bound to opt out of
    assert violated == opted, (sorted(violated), sorted(opted))
    assert violated == {"ch3_pendulum_ude2_dist", "ch3_pendulum_ude2_dist_analytic"}


def test_a_period_beyond_the_continuous_time_result_is_not_applicable():
    """The pendulum's first-order observer-controller (poles to -250/s) at T = 5 ms:
    T max|eig(M)| = 1.25, a first-order sampling excess as large as the bound itself, so
    (3.78) does not speak for this loop; the UDE at T / tau = 1 likewise for (2.47)."""
    v = _verdict("ch3_pendulum_ude1_dist", "control_period=0.005")
    assert v.verdict == "not applicable"
    assert any("beyond what the continuous-time result allows" in r and "1.25" in r for r in v.reasons)
    v = _verdict("ch2_ude1_sin_tau1ms", *CH2, "control_period=0.001")
    assert v.verdict == "not applicable" and "T / tau = 1" in " ".join(v.reasons)


def test_the_held_sigma_and_drift_of_the_sampled_ude_in_closed_form():
    """ude_hold_inputs on a record whose sigma ramps at 0.01/s and whose position ramps at
    0.3 m/s: half a period's change of each, sigma's and the drift s A x's; the (2.47)
    bound is mu / (1/tau - |sb|/2) plus (hold_sigma / tau + hold_drift) / |sb|."""
    import numpy as np

    from smc_mj.control.bounds import ude_bounds
    from smc_mj.harness.runner import Record
    from smc_mj.scenario import theorem_bound
    from smc_mj.scenario.judge import ude_hold_inputs

    spec, path = load_scenario("ch2_ude1_const_tau1ms", overrides=CH2)
    b = build(spec, where=str(path))
    T = spec.control_period
    t = np.arange(0.0, 3.0, T)
    n = len(t)
    x = np.column_stack([0.3 * t, np.full(n, 0.3)])
    e = 0.5 * t  # e' = 0.5: mu
    rec = Record(
        t=t,
        x=x,
        x_dot=np.zeros_like(x),
        x_hat=x,
        y=x,
        u=np.zeros((n, 1)),
        sigma=0.01 * t,
        e=e.reshape(n, 1),
        e_hat=e,
        ref=np.zeros((n, 0)),
        qpos=np.zeros((n, 1)),
    )
    held = ude_hold_inputs(b, rec, leads={"e_tilde": 0.0})["e_tilde"]
    s = np.asarray(spec.controller.s)
    sA, sb = s @ b.view.A, float(s @ b.view.B[:, 0])
    assert held["hold_sigma"] == pytest.approx(0.01 * T / 2, rel=1e-6)
    assert held["hold_drift"] == pytest.approx(abs(sA[0]) * 0.3 * T / 2, rel=1e-6)
    assert held["beta"] == pytest.approx(abs(sb), rel=1e-12)
    bound = theorem_bound(b, rec)
    tau = spec.controller.ude.tau
    expected = ude_bounds(sb, spec.controller.k, tau, 0.5)[0] + (held["hold_sigma"] / tau + held["hold_drift"]) / abs(
        sb
    )
    assert bound.e_tilde(0.5) == pytest.approx(expected, rel=1e-9)


def test_the_constant_disturbance_ude_bound_holds_with_its_held_signals_and_not_without(monkeypatch):
    """Section 2.7's constant disturbance at T / tau = 0.1: |e~| at 0.99 of (2.47) once the
    sampled UDE's held drift is counted; without that channel (a dropped term) 1.21 of the
    bound, past the allowance: violated."""
    assert _verdict("ch2_ude1_const_tau1ms").verdict == "holds"
    from smc_mj.families import _judging

    monkeypatch.setattr(_judging, "ude_hold_inputs", lambda *a, **kw: {})
    assert _verdict("ch2_ude1_const_tau1ms").verdict == "violated"
