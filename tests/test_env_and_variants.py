"""The dm_env view of a plant and the dm_control.mjcf model variants."""

import numpy as np
import pytest

from smc_mj.control.controllers.openloop import OpenLoop
from smc_mj.errors import ConfigError
from smc_mj.harness.disturbances import BodyWrench, SensorCorruption, build_signal
from smc_mj.harness.env import make_env
from smc_mj.harness.runner import run_closed_loop
from smc_mj.plants import analytic
from smc_mj.plants.linearize import linearize
from smc_mj.plants.models import ECP220, CartPole
from smc_mj.plants.variants import ecp220_variant

TIP_FORCE = BodyWrench(
    "pole", build_signal({"type": "sine", "amplitude": 0.5, "frequency": 3.0}), point=(0.0, 0.0, 1.0), label="tip"
)
NOISE = SensorCorruption(("pole_angle",), noise_std=1e-3)
SENSORS = ("cart_pos", "cart_vel", "pole_angle", "pole_rate")


def test_env_applies_exactly_the_runners_disturbances():
    x0 = [0.0, 0.1, 0.0, 0.0]
    rec = run_closed_loop(
        CartPole(control_period=1e-3),
        OpenLoop(lambda t: 0.1),
        duration=0.5,
        x0=x0,
        view="cartpole",
        sensors=SENSORS,
        disturbances=[TIP_FORCE],
        corruptions=[NOISE],
        seed=4,
    )
    env = make_env(
        CartPole(control_period=1e-3),
        time_limit=0.5,
        x0=x0,
        view="cartpole",
        sensors=SENSORS,
        disturbances=[TIP_FORCE],
        corruptions=[NOISE],
        seed=4,
    )
    ts = env.reset()
    obs = [np.concatenate([ts.observation[s] for s in SENSORS])]
    while not ts.last():
        ts = env.step(np.array([0.1]))
        obs.append(np.concatenate([ts.observation[s] for s in SENSORS]))
    obs = np.array(obs)
    # same states, same disturbance, same noise draws: the same measurements
    np.testing.assert_allclose(obs[: len(rec.y)], rec.y, rtol=0, atol=1e-12)
    assert np.abs(rec.y[:, 2] - rec.x[:, 1]).max() > 1e-4  # the noise is really there
    # and the tip force really acted: without it the pole moves differently
    free = run_closed_loop(CartPole(control_period=1e-3), OpenLoop(lambda t: 0.1), duration=0.5, x0=x0, view="cartpole")
    assert np.abs(free.x[:, 1] - rec.x[:, 1]).max() > 1e-3


def test_env_repeats_the_same_episode():
    env = make_env(
        CartPole(control_period=1e-3),
        time_limit=0.05,
        x0=[0.0, 0.1, 0.0, 0.0],
        view="cartpole",
        corruptions=[NOISE],
        seed=1,
    )
    runs = []
    for _ in range(2):
        ts = env.reset()
        seq = []
        while not ts.last():
            ts = env.step(np.array([0.0]))
            seq.append(ts.observation["pole_angle"][0])
        runs.append(seq)
    assert runs[0] == runs[1]


@pytest.mark.parametrize("weights, radius", [(0, 0.1), (2, 0.1), (4, 0.05)])
def test_brass_weights_change_the_reflected_inertia_physically(weights, radius):
    p = ECP220(control_period=1e-2, source=ecp220_variant(weights=weights, weight_radius=radius))
    A, B = linearize(p, p.view())
    ref = analytic.ECP220(m_wl=0.5 * weights, r_wl=radius)
    # J_wl0 of (6.83) uses the total brass mass, as the weights' own inertia does here
    assert B[1, 0] == pytest.approx(ref.k_hw / ref.J_r, rel=2e-3)


def test_compliant_belt_decouples_the_load_at_high_frequency():
    rigid = ECP220(control_period=1e-2)
    soft = ECP220(control_period=1e-2, source=ecp220_variant(belt="compliant", belt_stiffness=5.0))
    # instantaneous acceleration per volt: rigid sees J_r; compliant only drive + SR
    _, Br = linearize(rigid, rigid.view())
    _, Bs = linearize(soft, soft.view())
    a = analytic.ECP220()
    assert Bs[1, 0] == pytest.approx(a.k_hw / (a.J_d + a.J_p / a.gr_prime**2), rel=2e-3)
    assert Bs[1, 0] > 1.05 * Br[1, 0]
    assert soft.model.ntendon == 1 and soft.model.neq == 1


def test_backlash_lets_the_load_side_run_free_inside_the_dead_band():
    p = ECP220(control_period=1e-2, source=ecp220_variant(backlash=0.05))
    p.reset()
    p.data.ctrl[p.act_ids] = 1e-3
    for _ in range(10):
        p.step()
    sr = p.data.qpos[p.model.jnt_qposadr[p.joint_id("sr")]]
    drive = p.data.qpos[p.model.jnt_qposadr[p.joint_id("drive")]]
    # the drive has turned but, inside the play, the SR pulley has not followed
    assert drive / 6.0 > 0.005 and abs(sr) < 0.2 * drive / 6.0


def test_brake_friction_and_bad_options():
    p = ECP220(control_period=1e-2, source=ecp220_variant(brake_friction=0.2))
    assert p.model.dof_frictionloss[p.dof_of("load")] == pytest.approx(0.2)
    with pytest.raises(ConfigError, match="belt: unknown 'chain'; valid: rigid, compliant"):
        ecp220_variant(belt="chain")
    with pytest.raises(ConfigError, match="weights: an integer 0..4"):
        ecp220_variant(weights=5)
