"""dm_env's own conformance suite (``dm_env.test_utils.EnvironmentTestMixin``) on
every plant's ``make_env``: the action specs are bounded by the actuators' hardware
ranges, so actions a conforming client samples from the spec (the mixin uses the
minimum) are physical; episodes end (the time limit is a few periods) and restart.
Also the one-line errors of ``make_env`` for a bad ``x0``, ``view`` or ``sensors``."""

import unittest

import numpy as np
import pytest
from dm_env import test_utils

from smc_mj.errors import ConfigError
from smc_mj.harness.env import make_env
from smc_mj.plants.models import make_plant

# model -> (control period [s], view, x0): a state of each plant's first view
PLANTS = {
    "msd": (1e-3, "ch2", [0.1, 0.0]),
    "cartpole": (1e-3, "pendulum", [0.1, 0.0]),
    "flexible_joint": (1e-3, "physical", [0.0, 0.0, 0.0, 0.0]),
    "ecp220": (1e-3, "reflected", [0.0, 0.0]),
    "abs_rig": (1e-3, "slip", [0.0, 0.0]),
    "vehicle": (2e-3, "lateral", [0.0, 0.0]),
}


def _env(model, **kw):
    T, view, x0 = PLANTS[model]
    return make_env(make_plant(model, control_period=T), time_limit=8 * T, **{"x0": x0, "view": view, **kw})


def _conformance_case(model):
    class Case(test_utils.EnvironmentTestMixin, unittest.TestCase):
        def make_object_under_test(self):
            return _env(model)

        def make_action_sequence(self):  # the range's both ends and its middle, past a LAST
            spec = self.environment.action_spec()
            for k in range(20):
                yield np.array(
                    [spec.minimum, spec.maximum, (spec.minimum + spec.maximum) / 2][k % 3], dtype=float
                ).reshape(spec.shape)

    Case.__name__ = Case.__qualname__ = f"TestConformance_{model}"
    return Case


for _m in PLANTS:
    globals()[f"TestConformance_{_m}"] = _conformance_case(_m)


@pytest.mark.parametrize("model", list(PLANTS))
def test_action_spec_is_the_hardware_range_in_command_space(model):
    env = _env(model)
    spec = env.action_spec()
    lim = make_plant(model, control_period=PLANTS[model][0]).command_limits()
    assert np.isfinite(spec.minimum).all() and np.isfinite(spec.maximum).all()
    np.testing.assert_array_equal(spec.minimum, lim.lo)
    np.testing.assert_array_equal(spec.maximum, lim.hi)
    expected = {
        "msd": (-100, 100),
        "cartpole": (-20, 20),
        "flexible_joint": (-10, 10),
        "ecp220": (-10, 10),
        "abs_rig": (0, 1),
        "vehicle": (-0.5, 0.5),
    }[model]
    assert (float(spec.minimum[0]), float(spec.maximum[0])) == pytest.approx(expected)


def test_observation_specs_name_their_units():
    names = {k: v.name for k, v in _env("cartpole").observation_spec().items()}
    assert names["cart_pos"] == "cart_pos [m]" and names["pole_angle"] == "pole_angle [rad]"
    assert names["time"] == "time [s]"
    car = {k: v.name for k, v in _env("vehicle").observation_spec().items()}
    assert car["imu_acc"] == "imu_acc [m/s^2]" and car["imu_gyro"] == "imu_gyro [rad/s]"


@pytest.mark.parametrize(
    "kw, words",
    [
        ({"x0": [0.1, 0.0, 0.0]}, ["x0", "2 finite values", "x1, x2"]),
        ({"x0": [np.nan, 0.0]}, ["x0", "finite"]),
        ({"view": "nope"}, ["view", "unknown 'nope'", "valid: ch2"]),
        ({"sensors": ["nope"]}, ["sensors", "unknown 'nope'", "valid:"]),
        ({"sensors": "x_pos"}, ["sensors", "list of names"]),
    ],
)
def test_make_env_rejects_bad_input_in_one_line(kw, words):
    with pytest.raises(ConfigError) as err:
        _env("msd", **kw)
    msg = str(err.value)
    assert "\n" not in msg and all(w in msg for w in words), msg
