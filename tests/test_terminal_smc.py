"""The nonsingular terminal SMC with the UDE (:mod:`smc_mj.families.shipped.terminal_smc`) against the
paper's own statements (Feng, Yu and Man, Automatica 38 (2002)): on the surface the position
follows the closed-form finite-time trajectory, the surface is reached only with the
``eta sgn(sigma)`` part of the reaching law, and its golden bands bite."""

from __future__ import annotations

import numpy as np
import pytest

from smc_mj.errors import ConfigError
from smc_mj.families.shipped.terminal_smc import reaching_time
from smc_mj.harness.runner import run_closed_loop
from smc_mj.scenario import build, load_scenario

NAME = "tsmc_ch2_sin_tau1ms"
GAMMA, BETA = 5 / 3, 4.0


def _run(*overrides):
    spec, _ = load_scenario(NAME, overrides=list(overrides))
    built = build(spec)
    return built, run_closed_loop(built.plant, built.controller, **built.run_kwargs)


def test_on_the_surface_the_position_follows_the_finite_time_closed_form():
    """Started on sigma = 0 (x2(0) = -(beta x1(0))^(1/gamma)), under the physics' perturbed
    plant and its matched sine force, the UDE keeps sigma near 0 and x1 follows
    e1' = -(beta |e1|)^(1/gamma) sgn(e1): ``x1(t) = (1 - a beta^(1/gamma) t)^(1/a)``, ``a =
    1 - 1/gamma``, reaching 0 at ``t_s = gamma / ((gamma - 1) beta^(1/gamma))`` (1.088 s) and
    staying there."""
    x20 = -((BETA * 1.0) ** (1 / GAMMA))
    _, rec = _run(f"x0=[1.0,{x20!r}]", "duration=2.0", "metrics.window=[0.5,2.0]")
    a = 1 - 1 / GAMMA
    closed = np.clip(1.0 - a * BETA ** (1 / GAMMA) * rec.t, 0.0, None) ** (1 / a)
    assert np.max(np.abs(rec.x[:, 0] - closed)) < 5e-4  # measured 1.9e-4 (sigma's own peak 2.7e-3)
    t_s = reaching_time(1.0, beta=BETA, gamma=GAMMA)
    assert t_s == pytest.approx(1.0882, abs=1e-4)
    assert np.max(np.abs(rec.x[rec.t >= t_s, 0])) < 1e-4


def test_the_linear_reaching_law_alone_creeps_to_the_surface_and_k_s_reaches_it():
    """The surface's gain ``(gamma/beta) |e2|^(gamma - 1)`` vanishes at ``e2 = 0``: with
    ``k sigma`` alone sigma is still 0.09 after 4 s; with the saturated ``k_s`` term (the
    paper's ``eta sgn(sigma)``) it is inside 1e-3 from 1.5 s on."""
    _, slow = _run("controller.k_s=0.0", "duration=4.0", "metrics.window=[1.0,4.0]")
    assert abs(slow.sigma[-1, 0] if slow.sigma.ndim == 2 else slow.sigma[-1]) > 0.05
    _, fast = _run("duration=4.0", "metrics.window=[1.0,4.0]")
    sig = np.asarray(fast.sigma).reshape(-1)
    assert np.max(np.abs(sig[fast.t >= 1.5])) < 1e-3


@pytest.mark.parametrize(
    "override, match",
    [
        ("controller.p=4", r"controller: p, q: odd with 1 < p/q < 2"),
        ("controller.q=5", r"controller: p, q: odd with 1 < p/q < 2 .*got 5/5"),
        ("controller.setpoint=[0.0,0.0]", None),
    ],
)
def test_the_table_is_checked(override, match):
    if match is None:
        load_scenario(NAME, overrides=[override])
        return
    with pytest.raises(ConfigError, match=match):
        load_scenario(NAME, overrides=[override])


def test_a_plant_that_is_not_a_second_order_chain_is_refused_naming_the_view(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        'extends = "mm_cartpole_eid"\nsensors = []\n[controller]\ntype = "terminal_smc"\nbeta = 1.0\nk = 1.0\n'
        'ude = { tau = 0.01 }\n[metrics]\nbounds = "report"\n'
    )
    spec, _ = load_scenario(f)
    with pytest.raises(ConfigError, match=r"needs a second-order chain x1' = x2.*the view has A\[0\]"):
        build(spec, where=str(f))


def test_its_fast_bands_bite_on_a_ten_percent_gain_change():
    from smc_mj.studies import golden

    rec = golden.load(NAME, golden.FAST_DIR)
    base = golden.FAST_CASES[NAME]
    assert all(ok for *_, ok in golden.compare(golden.metrics_of(NAME, base), rec))
    for over in ("controller.k_s=5.5", "controller.beta=4.4", "controller.ude.tau=0.0011"):
        rows = golden.compare(golden.metrics_of(NAME, [*base, over]), rec)
        assert not all(ok for *_, ok in rows), over
