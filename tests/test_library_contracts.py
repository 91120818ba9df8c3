"""Contracts of the control library: no mujoco, batching, shape and parameter errors."""

import subprocess
import sys

import numpy as np
import pytest

from smc_mj.control.controllers.laws import boundary_layer_smc, model_following_ude
from smc_mj.control.controllers.switching import BoundaryLayer, ReachingLaw, sat
from smc_mj.control.estimators.observers import AugmentedObserver
from smc_mj.control.estimators.ude import UDE, UDEParams
from smc_mj.control.sampled import SampledLTI
from smc_mj.errors import ConfigError, ShapeError
from smc_mj.plants.analytic import Ch2Example, Ch3Example, simulate_sampled

CONTROL_MODULES = [
    "smc_mj.control.surfaces",
    "smc_mj.control.estimators.ude",
    "smc_mj.control.estimators.eid",
    "smc_mj.control.estimators.dob",
    "smc_mj.control.estimators.observers",
    "smc_mj.control.controllers.laws",
    "smc_mj.control.delta",
    "smc_mj.control.design",
    "smc_mj.control.assumptions",
    "smc_mj.plants.analytic",
]


def test_control_maths_never_imports_mujoco():
    code = (
        "import sys\n"
        + "".join(f"import {m}\n" for m in CONTROL_MODULES)
        + "bad = [m for m in sys.modules if m.split('.')[0] in ('mujoco', 'dm_control')]\n"
        + "print(bad); sys.exit(1 if bad else 0)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_batch_equals_single_runs():
    """Three initial conditions advanced as one batch give the single-run trajectories."""
    plant = Ch2Example()
    x0s = np.array([[1.0, 0.0], [-0.5, 0.3], [0.2, -1.0]])
    T = 1e-4

    def run(x0):
        ctl = boundary_layer_smc(
            [4.0, 1.0],
            plant.A,
            plant.b,
            k=5.0,
            rho=20.0,
            eps=0.02,
            period=T,
            ude=UDEParams(1e-3, 2),
            alpha=10.0,
            batch=len(x0),
        )
        ctl.reset(0.0, x0)
        return simulate_sampled(
            lambda t, x, u: plant.rhs(t, x, u, np.sin(t)), x0, lambda k, t, x: ctl.update(t, x), period=T, duration=0.3
        )[1:]

    xb, ub = run(x0s)
    for i in range(3):
        xi, ui = run(x0s[i : i + 1])
        np.testing.assert_allclose(xb[:, i], xi[:, 0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ub[:, i], ui[:, 0], rtol=1e-12, atol=1e-12)


def test_batched_nonlinear_model_following():
    A_m = np.array([[0.0, 1.0], [-36.0, -12.0]])
    ctl = model_following_ude(
        [0.0, 1.0], A_m, [0.0, 36.0], f=Ch3Example.f, g=Ch3Example.g, k=2.0, ude=UDEParams(1e-3), period=1e-3, batch=4
    )
    x = np.random.default_rng(0).normal(size=(4, 2)) * 0.1
    ctl.reset(0.0, x, np.zeros(4))
    u = ctl.update(0.0, x, np.ones(4))
    assert u.shape == (4,) and np.all(np.isfinite(u))


def test_shape_errors_name_the_expected_shape():
    with pytest.raises(ShapeError, match=r"L: expected shape \(2, 1\), got \(3, 1\)"):
        AugmentedObserver(np.eye(2), [0.0, 1.0], [[1.0, 0.0]], np.ones((3, 1)), [], period=1e-3)
    with pytest.raises(ShapeError, match="C: expected shape"):
        AugmentedObserver(np.eye(2), [0.0, 1.0], [[1.0, 0.0, 0.0]], np.ones((2, 1)), [], period=1e-3)
    with pytest.raises(ConfigError, match=r"z0: expected shape \(2,\) or \(1, 2\)"):
        SampledLTI(np.eye(2), np.ones((2, 1)), period=1e-3).reset(np.ones(3))


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: UDEParams(tau=0.0), "tau: must be a finite time constant > 0"),
        (lambda: UDEParams(tau=1e-3, order=0), "order: must be an integer >= 1"),
        (lambda: ReachingLaw(k_l=-1.0), "k_l: must be a finite number > 0"),
        (lambda: BoundaryLayer(rho=1.0, eps=0.1, inner="tanh"), "inner: unknown 'tanh'; valid: sat, estimate"),
        (
            lambda: SampledLTI(np.eye(1), np.eye(1), period=1e-3, time_base="z"),
            "time_base: unknown 'z'; valid: continuous, delta",
        ),
        (lambda: UDE(UDEParams(1e-3), period=-1.0), "period: must be > 0"),
    ],
)
def test_invalid_parameters_raise_config_errors(make, match):
    with pytest.raises(ConfigError, match=match):
        make()


def test_switching_laws():
    x = np.array([-1.0, -0.01, 0.0, 0.005, 2.0])
    np.testing.assert_allclose(sat(x, 0.01), [-1.0, -1.0, 0.0, 0.5, 1.0])
    law = ReachingLaw(k_l=10.0, k_s=2.0, eps=0.01)
    np.testing.assert_allclose(law(x), 10 * x + 2 * sat(x, 0.01))
    # corrected (2.14): continuous at the layer edge
    layer = BoundaryLayer(rho=3.0, eps=0.02, inner="sat")
    un_in, _ = layer(np.array([0.02 - 1e-12]), np.zeros(1))
    un_out, _ = layer(np.array([0.02 + 1e-12]), np.zeros(1))
    assert abs(un_in[0] - un_out[0]) < 1e-9
