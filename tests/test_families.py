"""Controller families as plugins: the registry (shipped modules, entry points, ``module:Class``),
its one-line errors, and the out-of-tree example ``examples/plugin_controller`` run through the
whole harness, its law checked against its own closed-form bound."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from smc_mj.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "plugin_controller"
SHIPPED = {
    "adrc",
    "boundary_layer",
    "delta_model_following",
    "lqr",
    "model_following",
    "smc_eid",
    "super_twisting",
    "terminal_smc",
}


def _cli(*args, cwd=None, pythonpath=()):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([*map(str, pythonpath), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run(
        [sys.executable, "-m", "smc_mj.cli", "--quiet", *args], capture_output=True, text=True, cwd=cwd, env=env
    )


def test_every_shipped_family_is_one_module_registered_under_its_name():
    """Each module of smc_mj/families/shipped/ (not starting with ``_``) registers the family its file
    is named after, and the registry holds those eight (entry points may add more)."""
    from smc_mj.families import family_of, registered

    modules = {p.stem for p in (ROOT / "smc_mj" / "families" / "shipped").glob("*.py") if not p.stem.startswith("_")}
    assert modules == SHIPPED
    assert SHIPPED <= set(registered())
    for name in SHIPPED:
        fam = family_of(name)
        assert fam.name == name and type(fam).__module__ == f"smc_mj.families.shipped.{name}"


def _scenario(tmp_path, controller: str) -> Path:
    f = tmp_path / "s.toml"
    f.write_text(f'extends = "ch2_ude1_sin_tau1ms"\nmargins = []\n[controller]\n{textwrap.dedent(controller)}')
    return f


@pytest.mark.parametrize(
    "controller, match",
    [
        (
            'type = "pid"\n',
            r"controller\.type: unknown type 'pid'; valid: adrc, boundary_layer, .*'package\.module:Family'",
        ),
        ('type = "boundary_layr"\n', r"unknown type 'boundary_layr' \(did you mean 'boundary_layer'\?\)"),
        ('type = "no_such_pkg.mod:Fam"\n', r"controller\.type: cannot import module 'no_such_pkg\.mod'"),
        ('type = "smc_mj.errors:Nothing"\n', r"controller\.type: module 'smc_mj\.errors' has no attribute 'Nothing'"),
        ('type = "smc_mj.errors:ConfigError"\n', r"controller\.type: 'smc_mj\.errors:ConfigError' is not a controller"),
        ('type = "smc_mj.families"\n', r"controller\.type: unknown type 'smc_mj\.families'"),
        ('type = "lqr"\noutput = [1.0, 0.0]\nbandwidth = 2.0\nkk = 1\n', r"controller\.kk: unknown field; valid: "),
    ],
)
def test_a_controller_type_that_names_no_family_is_one_line_naming_the_field(tmp_path, controller, match):
    from smc_mj.scenario import load_scenario

    with pytest.raises(ConfigError, match=match) as err:
        load_scenario(_scenario(tmp_path, controller))
    assert "\n" not in str(err.value)


def test_a_controller_table_without_a_type_lists_the_families(tmp_path):
    from smc_mj.scenario import load_scenario

    base = (ROOT / "scenarios" / "_ch2_base.toml").read_text()
    f = tmp_path / "s.toml"
    f.write_text(base.replace('type = "boundary_layer"\n', ""))
    with pytest.raises(ConfigError, match=r"s\.toml: controller\.type: missing; valid: adrc, boundary_layer, "):
        load_scenario(f)


def test_a_family_module_that_fails_as_it_runs_is_one_line(tmp_path, monkeypatch):
    from smc_mj.scenario import load_scenario

    (tmp_path / "fails_here.py").write_text("raise RuntimeError('no\\nlicence')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ConfigError, match=r"importing module 'fails_here' fails \(RuntimeError: no licence\)") as err:
        load_scenario(_scenario(tmp_path, 'type = "fails_here:Mine"\n'))
    assert "\n" not in str(err.value)


def test_the_console_script_refuses_an_unknown_family_with_exit_2_and_one_line(tmp_path):
    res = _cli("run", str(_scenario(tmp_path, 'type = "my.pkg:Mine"\n')), "--out", str(tmp_path / "o"))
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "controller.type: cannot import module 'my.pkg'" in res.stderr
    assert "Traceback" not in res.stderr


def test_a_family_registered_twice_under_one_name_is_an_error_naming_both():
    from smc_mj.families import Family, FamilySpec, register

    class Twice(Family):
        name = "lqr"
        Spec = FamilySpec

        def build(self, spec, ctx):
            raise AssertionError("never built")

        def label(self, spec):
            return "twice"

    twice = r"'lqr' is registered twice \(smc_mj\.families\.shipped\.lqr:LQR and .*Twice\)"
    with pytest.raises(ConfigError, match=twice):
        register(Twice)
    with pytest.raises(ConfigError, match=r"needs a name \(str\) and a Spec"):
        register(type("NoSpec", (Family,), {"name": "nospec"}))
    with pytest.raises(ConfigError, match=r"NoLaw does not define build, label; a family needs both"):
        register(type("NoLaw", (Family,), {"name": "nolaw", "Spec": FamilySpec}))
    with pytest.raises(TypeError):  # nor can one be made by hand
        type("NoLabel", (Family,), {"name": "nolabel", "Spec": FamilySpec, "build": lambda self, s, c: None})()


def test_the_example_family_gets_the_harness_by_reference_with_its_table_checked(tmp_path, monkeypatch):
    """``type = "module:Class"`` imports a family from PYTHONPATH: its table's errors name
    their field, and its run's uncertainty estimate meets the closed form the tutorial states:
    ``e~' = -e~/tau + e'`` so ``|e~| <= tau max|e'|`` once the start has decayed."""
    from smc_mj.harness.runner import run_closed_loop
    from smc_mj.scenario import build, load_scenario, run_metrics

    monkeypatch.syspath_prepend(str(EXAMPLE))
    ref = 'type = "smc_state_feedback_ude:StateFeedbackUDE"\n'
    with pytest.raises(ConfigError, match=r"controller\.taux: unknown field \(did you mean 'tau'\?\); valid: "):
        load_scenario(_scenario(tmp_path, ref + "poles = [-4.0, -6.0]\ntau = 0.001\ntaux = 0.001\n"))
    with pytest.raises(ConfigError, match=r"controller\.poles: 3 poles for the 2 states"):
        build(load_scenario(_scenario(tmp_path, ref + "poles = [-4.0, -6.0, -7.0]\ntau = 0.001\n"))[0])
    spec, _ = load_scenario(_scenario(tmp_path, ref + "poles = [-4.0, -6.0]\ntau = 0.01\n"))
    built = build(spec)
    assert built.family.label(spec.controller) == "state feedback + UDE"
    rec = run_closed_loop(built.plant, built.controller, **built.run_kwargs)
    m = run_metrics(built, rec)
    T = spec.control_period
    e = rec.e[:, 0]
    late = rec.t >= 1.0  # the filter's start (tau = 10 ms) long decayed
    mu = np.max(np.abs(np.diff(e) / T)[late[1:]])
    worst = np.max(np.abs(e - np.asarray(rec.e_hat).reshape(-1))[late])
    # the bound is tau mu (the first-order filter's error; a slow e' meets it: e~ = tau e'),
    # the sampled realisation holds u and x over a period: a few T mu on top
    assert 0.9 * spec.controller.tau * mu < worst <= (spec.controller.tau + 3 * T) * mu
    # the eigenvalues the state feedback placed: the error decays as e^(-4 t)
    A_cl = built.view.A - np.outer(built.view.B[:, 0], built.controller.K)
    assert np.allclose(np.sort(np.linalg.eigvals(A_cl).real), [-6.0, -4.0], atol=1e-9)
    assert m["rms_x1_error"] < 1e-3


def test_the_example_family_joins_the_thesis_group_in_compare(tmp_path, monkeypatch):
    from smc_mj.studies.compare import groups_of

    monkeypatch.syspath_prepend(str(EXAMPLE))
    f = _scenario(tmp_path, 'type = "smc_state_feedback_ude:StateFeedbackUDE"\npoles = [-4.0, -6.0]\ntau = 0.001\n')
    groups = groups_of([str(f)])
    assert list(groups) == ["ch2_ude1_sin_tau1ms"]
    assert groups["ch2_ude1_sin_tau1ms"][0] == "ch2_ude1_sin_tau1ms" and groups["ch2_ude1_sin_tau1ms"][-1] == str(f)
    assert "baseline_ch2_msd_lqr" in groups["ch2_ude1_sin_tau1ms"]


def _venv_with_wheels(tmp_path) -> Path:
    """A fresh venv with the smc_mj wheel and the example's wheel installed (its
    dependencies from the machine's own site-packages, as a user's environment has them)."""
    wheels = tmp_path / "wheels"
    for src in (ROOT, EXAMPLE):
        work = tmp_path / f"src_{src.name}"
        shutil.copytree(src, work, ignore=shutil.ignore_patterns(".git", "renders", "site", "build", "*.egg-info"))
        subprocess.run(
            [sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", str(wheels), str(work)],
            check=True,
            capture_output=True,
        )
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    py = venv / "bin" / "python"
    subprocess.run(
        [str(py), "-m", "pip", "install", "--no-deps", "--force-reinstall", *map(str, wheels.glob("*.whl"))],
        check=True,
        capture_output=True,
    )
    return py


@pytest.mark.slow
def test_the_example_package_validates_its_family_from_its_own_folder(tmp_path):
    """The tutorial end to end: the example and smc_mj built as wheels into a fresh venv; from
    the example's own folder (its [tool.smc-mj]) the entry point names the family, and
    ``run``, ``sweep``, ``golden --update`` then ``golden`` work, a 10 % change of its gain
    fails its bands, and its pytest suite passes."""
    py = _venv_with_wheels(tmp_path)
    proj = tmp_path / "project"
    shutil.copytree(EXAMPLE, proj, ignore=shutil.ignore_patterns("golden", "*.egg-info", "build"))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}

    def smc(*args):
        return subprocess.run(
            [str(py), "-m", "smc_mj.cli", "--quiet", *args], cwd=proj, env=env, text=True, capture_output=True
        )

    where = subprocess.run(
        [
            str(py),
            "-c",
            "import importlib\n"
            "for m in ('smc_mj', 'smc_mj.families', 'smc_mj.families.shipped.lqr', 'smc_mj.plants.msd',\n"
            "          'smc_state_feedback_ude'):\n"
            "    print(importlib.import_module(m).__file__)",
        ],
        cwd=tmp_path,  # not the project folder: the installed package
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    # the wheel, not this checkout: every smc_mj module the family needs is the venv's own
    assert where.strip() and all(str(tmp_path / "venv") in line for line in where.split()), where
    scen = "scenarios/ch2_state_feedback_ude.toml"
    res = smc("run", scen, "--out", str(tmp_path / "run"))
    assert res.returncode == 0 and "check rms_x1_error < 0.01          pass" in res.stdout, res.stderr[-2000:]
    ran = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert ran["controller"] == {"type": "state_feedback_ude", "label": "state feedback + UDE"}
    res = smc("report", str(tmp_path / "run"), "--out", str(tmp_path / "report.html"))
    assert res.returncode == 0 and "controller: state feedback + UDE" in (tmp_path / "report.html").read_text()
    res = smc("sweep", scen, "--vary", "controller.tau=0.001,0.002", "--out", str(tmp_path / "sweep"))
    assert res.returncode == 0 and "2 runs: 2 ok" in res.stdout + res.stderr, res.stderr[-2000:]
    res = smc("golden", "--update")
    assert res.returncode == 0 and (proj / "golden" / "ch2_state_feedback_ude.json").exists(), res.stderr[-2000:]
    res = smc("golden")
    assert res.returncode == 0 and "1 passed, 0 failed" in res.stdout, res.stdout[-2000:]
    res = smc("golden", "ch2_state_feedback_ude", "--set", "controller.poles=[-4.4,-6.6]")
    assert res.returncode == 1 and "OUT OF BAND" in res.stdout, res.stdout[-2000:]
    res = subprocess.run(
        [str(py), "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n0"],
        cwd=proj,
        env=env,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0 and "1 passed" in res.stdout, res.stdout[-2000:]


def test_a_shipped_plant_is_its_mjcf_and_one_module():
    """The registry is the plant modules' ``MODEL`` classes, one per MJCF under models/ (but
    the shared ``common.xml``), and the scenario schema's model names are those and the
    analytic ones: no second list to keep."""
    from smc_mj.plants.registry import PLANTS
    from smc_mj.scenario import ANALYTIC_MODELS, SHIPPED_MODELS

    assert set(PLANTS) == {p.stem for p in (ROOT / "models").glob("*.xml")} - {"common"}
    assert SHIPPED_MODELS == (*PLANTS, *ANALYTIC_MODELS)
    assert {module.rpartition(".")[2] for module, _ in PLANTS.values()} == set(PLANTS)  # one module each


def test_a_new_plant_module_is_registered_without_editing_any_list(tmp_path):
    """In a copy of the package, one new module with a ``MODEL`` class (here a second name for
    the mass-spring-damper's MJCF) is a model scenarios may name, and builds."""
    pkg = tmp_path / "smc_mj"
    shutil.copytree(ROOT / "smc_mj", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    for data in ("models", "scenarios"):  # beside the package, as in a checkout
        (tmp_path / data).symlink_to(ROOT / data)
    (pkg / "plants" / "msd_twin.py").write_text(
        "from smc_mj.plants.msd import MSD\n\n\nclass MSDTwin(MSD):\n"
        '    """The msd again, under another name."""\n\n    MODEL = "msd_twin"\n\n'
        "    def __init__(self, *, control_period, source=None, actuators=None):\n"
        '        super().__init__(control_period=control_period, source=source or "msd", actuators=actuators)\n'
    )
    code = (
        "from smc_mj.scenario import SHIPPED_MODELS\n"
        "from smc_mj.plants.models import make_plant\n"
        "assert 'msd_twin' in SHIPPED_MODELS, SHIPPED_MODELS\n"
        "p = make_plant('msd_twin', control_period=1e-3)\n"
        "print(type(p).__name__, p.view().names)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip() == "MSDTwin ('x1', 'x2')"


def test_a_family_whose_build_breaks_the_contract_is_one_line_naming_it(tmp_path, monkeypatch):
    """A build that returns no ``Design``, a ``Design`` whose reference the harness cannot
    drive, or a controller without ``reset``/``update``: each refused at build, naming the
    family."""
    from smc_mj.scenario import build, load_scenario

    (tmp_path / "broken_families.py").write_text(
        textwrap.dedent(
            """
            from smc_mj.families import Design, Family, FamilySpec

            class Base(Family):
                Spec = FamilySpec
                def label(self, spec):
                    return "broken"

            class NoDesign(Base):
                name = "broken_no_design"
                def build(self, spec, ctx):
                    return object()

            class BadReference(Base):
                name = "broken_reference"
                def build(self, spec, ctx):
                    return Design(controller=None, reference="u_m")

            class NoUpdate(Base):
                name = "broken_update"
                def build(self, spec, ctx):
                    return Design(controller=object())
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    for cls, match in (
        ("NoDesign", r"broken_families:NoDesign\.build returned object, not a Design"),
        ("BadReference", r"broken_families:BadReference\.build's Design\.reference is 'u_m'; valid: "),
        ("NoUpdate", r"broken_families:NoUpdate's controller has no reset or update method"),
    ):
        spec, _ = load_scenario(_scenario(tmp_path, f'type = "broken_families:{cls}"\n'))
        with pytest.raises(ConfigError, match=match) as err:
            build(spec, where="s.toml")
        assert str(err.value).startswith("s.toml: controller.type: ")


def test_the_example_family_brings_its_own_compiled_law(tmp_path, monkeypatch):
    """The out-of-tree family's optional compiled law (in its own package) runs on the
    compiled loop and records what its Python law records, to 1e-9 of each array's scale."""
    from smc_mj.harness import compiled, compiled_cover
    from smc_mj.harness.runner import run_closed_loop
    from smc_mj.scenario import build, load_scenario

    monkeypatch.syspath_prepend(str(EXAMPLE))
    ref = 'type = "smc_state_feedback_ude:StateFeedbackUDE"\npoles = [-4.0, -6.0]\ntau = 0.01\n'
    f = _scenario(tmp_path, ref)
    out = []
    for mode in ("0", "1"):
        monkeypatch.setenv(compiled.ENV, mode)
        b = build(load_scenario(f, overrides=["duration=1.0", "metrics.window=[0.5,1.0]"])[0])
        assert compiled_cover.path_for(b)[0] == ("loop" if mode == "1" else "reference")
        out.append(run_closed_loop(b.plant, b.controller, **b.run_kwargs).arrays())
    for k in out[0]:
        scale = max(1.0, float(np.abs(out[0][k]).max())) if out[0][k].size else 1.0
        np.testing.assert_allclose(out[1][k], out[0][k], rtol=0, atol=1e-9 * scale, err_msg=k)
    assert np.abs(out[0]["e_hat"]).max() > 0
