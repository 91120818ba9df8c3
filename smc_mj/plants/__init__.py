"""Plants: MuJoCo wrappers (import mujoco) and the thesis' analytic models
(:mod:`smc_mj.plants.analytic`, numpy only). This package ``__init__`` imports
nothing so that the analytic models stay free of mujoco."""
