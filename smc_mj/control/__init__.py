"""Control maths: surfaces, switching laws, controllers, UDE/low-pass/EID/DO, observers, sampled blocks, delta, design.
May import numpy, scipy, python-control, smc_mj.errors and itself; never mujoco, dm_control or the rest of smc_mj."""
