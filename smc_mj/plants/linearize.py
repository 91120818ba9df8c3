"""Continuous-time linearisation of a MuJoCo plant in a state view.

``mujoco.mjd_transitionFD`` refuses the RK4 integrator and gives discrete-time
matrices; here ``A = d x'/d x`` and ``B = d x'/d u`` are central differences of
``mj_forward``'s ``qacc`` (through the view's lift and rate maps), valid for any
integrator and directly comparable with the thesis' continuous ``A, B``.

Plants with a nonlinear view (the vehicle) set the state through ``reset_view`` and
their own internal states (tyre lag) to the quasi-static values of the thesis'
model (``quasi_static``), then write their per-step forces before ``mj_forward``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from smc_mj.plants.mujoco_plant import MujocoPlant, StateView


def linearize(plant: MujocoPlant, view: StateView, x0=None, u0=None, *, eps: float = 1e-6):
    """``(A, B)`` of ``view`` at state ``x0`` (default 0) and input ``u0`` (default 0)."""
    m, d = plant.model, mujoco.MjData(plant.model)
    n = len(view.names)
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float)
    act = np.array([plant.actuator_id(a) for a in view.inputs], dtype=int)
    u0 = np.zeros(act.size) if u0 is None else np.asarray(u0, dtype=float)

    def rate(x, u):
        d.qpos[:], d.qvel[:] = view.lift(x)
        d.ctrl[:] = 0.0
        d.ctrl[act] = u
        mujoco.mj_forward(m, d)
        return view.rate(d)

    if not isinstance(view, StateView):  # a nonlinear view: the plant sets its own state

        def rate(x, u):  # noqa: F811
            plant.reset_view(x)
            pd = plant.data
            pd.ctrl[:] = 0.0
            pd.ctrl[act] = u
            plant.quasi_static()
            write = plant.force_callback()
            if write is not None:
                write(pd)
            mujoco.mj_forward(m, pd)
            return view.rate(pd)

    A = np.empty((n, n))
    B = np.empty((n, act.size))
    for i in range(n):
        h = eps * max(1.0, abs(x0[i]))
        dx = np.zeros(n)
        dx[i] = h
        A[:, i] = (rate(x0 + dx, u0) - rate(x0 - dx, u0)) / (2 * h)
    for j in range(act.size):
        h = eps * max(1.0, abs(u0[j]))
        du = np.zeros(act.size)
        du[j] = h
        B[:, j] = (rate(x0, u0 + du) - rate(x0, u0 - du)) / (2 * h)
    return A, B
