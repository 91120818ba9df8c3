"""Units everywhere: every view state and input has one, every metric has a unit and a
description, plots and the console show them, metrics that do not apply are omitted."""

import json

import numpy as np
import pytest

from smc_mj.harness import metrics
from smc_mj.plants.models import plant_classes

SI = {"m", "m/s", "rad", "rad/s", "rad/s^2", "rad/s^3", "N", "V", "N m", "1", "1/s", "PWM"}


@pytest.mark.parametrize("model", sorted(plant_classes()))
def test_every_view_state_and_input_has_a_unit(model):
    plant = plant_classes()[model](control_period=0.01)
    for name, view in plant.views.items():
        assert len(view.units) == len(view.names), (model, name)
        assert len(view.input_units) == len(view.inputs), (model, name)
        assert set(view.units) | set(view.input_units) <= SI, (model, name, view.units)


def test_the_units_follow_the_states():
    from smc_mj.plants.models import CartPole, FlexibleJoint

    cp = CartPole(control_period=0.01).view("cartpole")
    assert dict(zip(cp.names, cp.units, strict=True)) == {
        "cart": "m",
        "angle": "rad",
        "cart_rate": "m/s",
        "rate": "rad/s",
    }
    ph = FlexibleJoint(control_period=0.01).view("phase")
    assert ph.units == ("rad", "rad/s", "rad/s^2", "rad/s^3") and ph.input_units == ("V",)


def test_every_metric_has_a_unit_and_a_description():
    assert set(metrics.METRICS) == set(metrics.METRIC_NAMES) | set(metrics.BOOLEAN_METRICS)
    assert all(i.description for i in metrics.METRICS.values())


@pytest.mark.parametrize(
    "name, sigma, tracking, u, mu",
    [
        ("ch2_ude2_sin", "m/s", "m", "N", "N/s^j"),  # S = [4, 1]; no bound (layer-free UDE2)
        ("ch3_pendulum_ude2_dist", "rad/s (weight 1.46)", "rad", "N", "N/s^2"),  # b^T x + z
        ("ch5_steering_dlc_case1_mu0p3", "rad/s", "rad/s", "rad", "rad/s"),  # S on the yaw rate
        ("ch2_flexible_joint_tau1ms", "rad/s^3", "rad", "V", "V/s^j"),  # phase variables
    ],
)
def test_run_units_come_from_the_view_the_surface_and_the_tracking_error(name, sigma, tracking, u, mu):
    from smc_mj.scenario import bound_for, build, load_scenario, run_units

    built = build(load_scenario(name)[0])
    units = run_units(built, bound_for(built))
    assert (units["rms_sigma"], units["rms_tracking"], units["rms_u"], units["mu"]) == (sigma, tracking, u, mu)
    assert units["chattering"] == f"{u}/s" and units["reaching_time"] == "s"
    assert units["rms_e_tilde"] == u  # e enters as u_n = -e_hat: the input's unit


def test_weighted_unit_and_applicable():
    assert metrics.weighted_unit([4.0, 1.0], ("m", "m/s")) == "m/s"
    assert metrics.weighted_unit([60.0, 0.0], ("1", "N m")) == "1 (weight 60)"
    assert metrics.applicable({"a": 1.0, "b": float("nan"), "c": None, "d": False}) == {"a": 1.0, "d": False}
    assert metrics.with_unit(0.01234, "rad") == "0.01234 rad" and metrics.with_unit(3.0, "1") == "3"


def test_plots_label_every_axis_with_its_unit(tmp_path, monkeypatch):
    import matplotlib.axes

    from smc_mj.outputs.plots import plot_run

    seen = []
    orig = matplotlib.axes.Axes.set_ylabel
    monkeypatch.setattr(
        matplotlib.axes.Axes,
        "set_ylabel",
        lambda self, text, *a, **k: (seen.append(text), orig(self, text, *a, **k))[1],
    )
    n = 50
    t = np.linspace(0, 1, n)
    arrays = {
        "t": t,
        "x": np.c_[np.sin(t), np.cos(t)],
        "x_hat": np.c_[np.sin(t), 0.9 * np.cos(t)],
        "u": np.ones((n, 1)),
        "sigma": np.zeros(n),
        "e": np.ones((n, 1)),
        "e_hat": np.ones(n),
    }
    plot_run(
        arrays,
        tmp_path,
        state_names=("angle", "rate"),
        state_units=("rad", "rad/s"),
        input_unit="N",
        sigma_unit="rad/s",
    )
    assert seen == [
        "angle [rad]",
        "rate [rad/s]",
        "u [N]",
        "sigma [rad/s]",
        "e [N]",
        "e - e_hat [N]",
        "x - x_hat [per state]",
    ]


def test_the_console_and_metrics_json_carry_units_and_omit_what_does_not_apply(tmp_path, capsys):
    from smc_mj.cli import main

    out = tmp_path / "r"
    assert (
        main(
            [
                "run",
                "ch3_pendulum_ude2_dist",
                "--set",
                "duration=0.2",
                "--set",
                "metrics.window=[0.1,0.2]",
                "--set",
                "metrics.checks=[]",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    lines = capsys.readouterr().out.splitlines()
    rms_u = next(ln for ln in lines if ln.split()[:1] == ["rms_u"])
    assert rms_u.endswith(" N") and "nan" not in "\n".join(lines).lower()
    res = json.loads((out / "metrics.json").read_text())
    assert "stopping_time" not in res["metrics"]  # no such result for a cart-pole
    assert res["units"]["rms_tracking"] == "rad" and res["units"]["ub_sigma"] == "rad/s (weight 1.46)"
