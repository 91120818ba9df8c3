"""The per-process memo of the design maths (smc_mj/control/memo.py) and the compiled-model
cache of :func:`smc_mj.plants.mujoco_plant.load_model`: a hit returns the bits a fresh
computation would, each caller gets its own copy, and only exactly equal arguments hit."""

from __future__ import annotations

import os
import shutil

import mujoco
import numpy as np
import pytest

from smc_mj.control import design
from smc_mj.control.memo import exact_key, fresh, memo
from smc_mj.errors import DesignError, ModelError


def test_the_key_tells_apart_what_equality_would_merge():
    """0.0 and -0.0 compare equal, 1 == 1.0 == True and a list equals nothing of another
    kind: their results can differ (a pole at -0.0, an int period), so their keys do; a
    NaN, unequal to itself, still finds its own key."""
    assert exact_key(0.0) != exact_key(-0.0)
    assert len({exact_key(1), exact_key(1.0), exact_key(True)}) == 3
    assert exact_key([1.0, 2.0]) != exact_key((1.0, 2.0)) != exact_key(np.array([1.0, 2.0]))
    assert exact_key(float("nan")) == exact_key(float("nan"))
    a = np.arange(6.0)
    assert exact_key(a) != exact_key(a.reshape(2, 3)) != exact_key(a.astype(np.float32))
    assert exact_key(a[::2]) == exact_key(np.array([0.0, 2.0, 4.0]))  # a view by its values
    big = np.linspace(0.0, 1.0, 4000)  # digested: one ulp anywhere is another key
    other = big.copy()
    other[2345] = np.nextafter(other[2345], 2.0)
    assert exact_key(big) == exact_key(big.copy()) and exact_key(big) != exact_key(other)
    assert exact_key({"b": 1.0, "a": range(3)}) == exact_key({"a": range(3), "b": 1.0})


def test_a_hit_is_a_copy_of_what_the_call_returned():
    calls = []

    @memo(maxsize=2)
    def f(x, *, scale=1.0):
        calls.append(1)
        return {"y": np.asarray(x) * scale, "n": [np.ones(2)]}

    first = f([1.0, 2.0])
    first["y"][0] = -5.0  # the caller's own copy
    first["n"][0][:] = 7.0
    second = f([1.0, 2.0])
    assert len(calls) == 1 and f.cache_info().hits == 1
    np.testing.assert_array_equal(second["y"], [1.0, 2.0])
    np.testing.assert_array_equal(second["n"][0], [1.0, 1.0])
    second["y"][1] = 9.0
    assert f([1.0, 2.0])["y"][1] == 2.0
    f([1.0, 2.0], scale=2.0)
    f([3.0])  # beyond maxsize 2: the least recently used ([1, 2], scale 1) leaves
    assert len(calls) == 3 and f.cache_info().size == 2
    f([1.0, 2.0])
    assert len(calls) == 4


def test_an_error_is_raised_again_and_an_unkeyable_argument_is_simply_called():
    calls = []

    @memo()
    def g(x):
        calls.append(x)
        if isinstance(x, float) and x == 0.0:
            raise DesignError("zero")
        return x

    for _ in range(2):
        with pytest.raises(DesignError):
            g(0.0)
    assert len(calls) == 2 and g.cache_info().size == 0  # errors are not stored
    thing = object()
    assert g(thing) is thing and g(thing) is thing
    boxed = np.array([[1.0]], dtype=object)  # its bytes are pointers: not a key
    g(boxed)
    boxed[0, 0] = 2.0
    assert g(boxed)[0, 0] == 2.0
    assert len(calls) == 6 and g.cache_info().size == 0


def test_the_observer_design_from_the_memo_is_the_computed_one():
    """A sweep's second run gets the design its first computed, bit for bit, as its own
    object: a caller's write into the gains reaches no later run."""
    A = np.array([[0.0, 1.0], [20.0, -0.5]])
    B = np.array([[0.0], [3.0]])
    C = np.array([[1.0, 0.0]])
    design.design_observer.cache_clear()
    first = design.design_observer(A, B, C, [-10.0, -20.0, -30.0], order=1)
    first.L[0, 0] = 1e9
    design.design_observer.cache_clear()
    fresh_design = design.design_observer(A, B, C, [-10.0, -20.0, -30.0], order=1)
    hit = design.design_observer(A.copy(), B.copy(), C.copy(), [-10.0, -20.0, -30.0], order=1)
    assert design.design_observer.cache_info().hits == 1
    assert hit is not fresh_design and hit.L is not fresh_design.L
    for name in ("L", "K_chain", "chain", "error_matrix", "eigenvalues"):
        np.testing.assert_array_equal(getattr(hit, name), getattr(fresh_design, name))
    np.testing.assert_allclose(np.sort(hit.eigenvalues.real), [-30.0, -20.0, -10.0], rtol=1e-9)
    assert fresh(hit).tau == hit.tau


def test_a_compiled_model_is_reused_as_a_copy_and_recompiled_after_an_edit(tmp_path):
    """The second load of one MJCF file is a copy of the first compile, the same bits (a
    trajectory identical to the last bit), independent of it (an edit of one model's
    mass leaves the other); an edit of the file, or of a file it includes, compiles it
    again; a malformed file is an error every time."""
    from smc_mj.plants import mujoco_plant
    from smc_mj.shipped import models_dir

    for name in ("cartpole.xml", "common.xml"):
        shutil.copy(models_dir() / name, tmp_path / name)
    path = tmp_path / "cartpole.xml"
    first = mujoco_plant.load_model(path)
    second = mujoco_plant.load_model(path)
    assert second is not first
    first.body_mass[:] *= 2.0
    fresh_model = mujoco.MjModel.from_xml_path(str(path))
    np.testing.assert_array_equal(second.body_mass, fresh_model.body_mass)

    def trajectory(model):
        data = mujoco.MjData(model)
        data.qpos[1] = 0.2
        out = []
        for _ in range(300):
            data.ctrl[:] = 0.3
            mujoco.mj_step(model, data)
            out.append(np.concatenate([data.qpos, data.qvel]))
        return np.array(out)

    assert np.array_equal(trajectory(second), trajectory(fresh_model))
    stat = os.stat(tmp_path / "common.xml")
    text = (tmp_path / "common.xml").read_text()
    (tmp_path / "common.xml").write_text(text.replace('rgba="0.62 0.64 0.68 1"', 'rgba="1 0 0 1"', 1))
    os.utime(tmp_path / "common.xml", ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    again = mujoco_plant.load_model(path)
    assert not np.array_equal(again.mat_rgba, second.mat_rgba)  # the include was read again
    path.write_text(path.read_text().replace("<mujoco", "<mujoco><<", 1))
    for _ in range(2):
        with pytest.raises(ModelError, match="malformed MJCF"):
            mujoco_plant.load_model(path)
