"""Plants: the MuJoCo wrappers, the per-model plants, the ABS rig, the vehicle, the analytic models.
May import control/, mujoco and the top-level helpers; never harness/, scenario/, studies/, outputs/ or cli/.

This package ``__init__`` imports nothing, so that the thesis' analytic models
(:mod:`smc_mj.plants.analytic`, numpy only) stay free of mujoco."""
