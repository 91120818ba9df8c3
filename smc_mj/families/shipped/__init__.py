"""The families smc_mj ships, one module each (the registry imports every module here); the
scenarios, studies, outputs and commands never import them by name."""
