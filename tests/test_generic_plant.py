"""Any MJCF as a plant (smc_mj.plants.generic): the view declared in the scenario, the
nominal (A, B) from MuJoCo, cached; dm_control's own cart-pole under SMC + EID."""

from __future__ import annotations

import numpy as np
import pytest

from smc_mj.errors import ConfigError, ModelError
from smc_mj.plants.generic import MJCFPlant
from smc_mj.plants.models import make_plant
from smc_mj.scenario import build, load_scenario, mjcf_file


@pytest.fixture(autouse=True)
def own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SMC_MJ_CACHE", str(tmp_path / "cache"))


def test_the_linearisation_of_our_cart_pole_is_the_thesis_4_state_model():
    """Read as a bare MJCF (no plant class), models/cartpole.xml linearised upright gives
    the A and B of the analytic 4-state cart-pole the shipped view is built on."""
    ref = make_plant("cartpole", control_period=1e-3).view("cartpole")
    v = MJCFPlant("cartpole", control_period=1e-3, joints=["slider", "hinge"], actuators=["force"]).view()
    assert v.names == ("slider", "hinge", "slider_rate", "hinge_rate")
    assert v.units == ("m", "rad", "m/s", "rad/s") and v.input_units == ("N",)
    np.testing.assert_allclose(v.A, ref.A, atol=1e-9)
    np.testing.assert_allclose(v.B, ref.B, atol=1e-9)


def test_the_linearisation_is_cached_by_the_model_and_the_point(tmp_path):
    kw = dict(control_period=1e-3, joints=["slider", "hinge"], actuators=["force"])
    a = MJCFPlant("cartpole", **kw).view()
    files = list((tmp_path / "cache" / "linear").glob("*.npz"))
    assert len(files) == 1
    b = MJCFPlant("cartpole", **kw).view()
    assert np.array_equal(a.A, b.A) and len(list((tmp_path / "cache" / "linear").glob("*.npz"))) == 1
    MJCFPlant("cartpole", **kw, operating_point=[0.0, 0.1, 0.0, 0.0])  # another point: another entry
    assert len(list((tmp_path / "cache" / "linear").glob("*.npz"))) == 2


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(ModelError, match="unknown joint 'cart'; valid joints: slider, hinge"):
        MJCFPlant("cartpole", control_period=1e-3, joints=["cart"], actuators=["force"])
    with pytest.raises(ModelError, match="unknown actuator 'motor'; valid actuators: force"):
        MJCFPlant("cartpole", control_period=1e-3, joints=["slider"], actuators=["motor"])
    with pytest.raises(ModelError, match="operating_point: 3 values for the 4 states"):
        MJCFPlant(
            "cartpole", control_period=1e-3, joints=["slider", "hinge"], actuators=["force"], operating_point=[0, 0, 0]
        )
    p = MJCFPlant(
        "cartpole",
        control_period=1e-3,
        joints=["slider", "hinge"],
        actuators=["force"],
        outputs={"y": {"slider": 1.0, "hinge_rte": 2.0}},
    )
    with pytest.raises(ModelError, match="'hinge_rte' is not a state; valid: slider, hinge, slider_rate"):
        p.measurement(["y"])


def test_a_declared_output_is_read_like_a_sensor():
    p = MJCFPlant(
        "cartpole",
        control_period=1e-3,
        joints=["slider", "hinge"],
        actuators=["force"],
        outputs={"flat": {"slider": 1.0, "hinge": -0.5, "hinge_rate": 2.0}},
    )
    p.reset_view([0.3, 0.1, 0.0, -0.2])
    p.forward()
    read, sizes = p.measurement(["flat", "pole_angle"])
    assert sizes == [("flat", 1), ("pole_angle", 1)]
    np.testing.assert_allclose(read(p.data), [0.3 - 0.05 - 0.4, 0.1], atol=1e-12)


def test_scenario_files_name_their_mjcf_and_bad_ones_are_one_line_errors(tmp_path, capsys):
    import shutil

    from smc_mj.cli import main

    shutil.copy(mjcf_file("dm_control:suite/pendulum.xml").parent / "pendulum.xml", tmp_path / "robot.xml")
    (tmp_path / "common").symlink_to(mjcf_file("dm_control:suite/pendulum.xml").parent / "common")
    (tmp_path / "mine.toml").write_text(
        'description = "my pendulum"\nmodel = "robot.xml"\nview = "state"\nx0 = [0.3, 0.0]\n'
        "duration = 1.0\ncontrol_period = 0.02\n"
        '[mjcf]\njoints = ["hinge"]\nactuators = ["torque"]\noperating_point = [3.141592653589793, 0.0]\n'
        '[controller]\ntype = "boundary_layer"\ns = [2.0, 1.0]\nk = 2.0\nrho = 1.0\neps = 0.5\ninner = "sat"\n'
    )
    spec, _ = load_scenario(tmp_path / "mine.toml")
    assert spec.model == str((tmp_path / "robot.xml").resolve())  # beside the file that names it
    built = build(spec)
    assert built.view.names == ("hinge", "hinge_rate")
    for body, msg in (
        (f'model = "{tmp_path}/robot.xml"\n', "needs [mjcf]"),
        ('model = "msd"\n[mjcf]\njoints = ["x"]\nactuators = ["force"]\n', "only for a model read"),
        ('model = "nothere.xml"\n[mjcf]\njoints = ["x"]\nactuators = ["force"]\n', "no such MJCF file"),
        ('model = "msdd"\n', "did you mean 'msd'"),
    ):
        bad = tmp_path / "bad.toml"
        bad.write_text(
            'description = "x"\nx0 = [0.0, 0.0]\nduration = 1.0\ncontrol_period = 0.02\n'
            + body
            + '[controller]\ntype = "boundary_layer"\ns = [1.0, 1.0]\nk = 1.0\nrho = 1.0\neps = 1.0\n'
        )
        assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2, body
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and msg in err, err


def test_dm_control_cart_pole_runs_smc_eid_on_a_mismatched_force():
    """The suite's own cart-pole (read from the installed dm_control): the tip force is
    labelled mismatched from MuJoCo; the scenario's flat output is C_f of the model's
    linearisation (a dm_control change that moves it fails here); the designed surface is
    Ackermann's (it reproduces the shipped cart-pole's hand-computed S); the EID holds the
    flat output within its design accuracy."""
    import control

    from smc_mj.control.design import sliding_surface
    from smc_mj.harness.runner import run_closed_loop
    from smc_mj.scenario import run_metrics

    spec, _ = load_scenario("dmc_cartpole_eid")
    assert spec.model == "dm_control:suite/cartpole.xml"
    assert "site-packages" in str(mjcf_file(spec.model)) or "dm_control" in str(mjcf_file(spec.model))
    built = build(spec)
    assert built.labels == {"tip_force": "mismatched"}
    A, B = built.view.A, built.view.B
    C_f = np.linalg.solve(np.asarray(control.ctrb(A, B)).T, np.eye(4)[-1])
    np.testing.assert_allclose(np.asarray(spec.controller.observer.C[0]), C_f / C_f[0], rtol=1e-9, atol=1e-12)
    mm, _ = load_scenario("mm_cartpole_eid")
    obs = build(mm).controller.observer
    np.testing.assert_allclose(sliding_surface(obs.A, obs.B, [-4.0, -4.0, -4.0]), mm.controller.S, rtol=1e-8)
    rec = run_closed_loop(built.plant, built.controller, **{**built.run_kwargs, "duration": 6.0})
    m = run_metrics(built, rec)
    assert m["rms_tracking"] < 0.012 and m["within_bound"]


def test_sliding_surface_places_the_sliding_dynamics():
    from smc_mj.control.design import sliding_surface
    from smc_mj.errors import DesignError

    ref = make_plant("cartpole", control_period=1e-3).view("cartpole")
    S = sliding_surface(ref.A, ref.B, [-2.0, -3.0, -5.0])
    assert S @ ref.B[:, 0] == pytest.approx(1.0)
    A_eq = (np.eye(4) - np.outer(ref.B[:, 0], S)) @ ref.A  # the equivalent-control loop
    eig = np.sort(np.linalg.eigvals(A_eq).real)
    np.testing.assert_allclose(eig, [-5.0, -3.0, -2.0, 0.0], atol=1e-8)
    with pytest.raises(DesignError, match="2 poles given; a 4-state sliding surface needs 3"):
        sliding_surface(ref.A, ref.B, [-1.0, -2.0])
    with pytest.raises(ConfigError, match="negative real part"):
        sliding_surface(ref.A, ref.B, [-1.0, -2.0, 0.5])
