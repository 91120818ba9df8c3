"""``smc-mj init DIR``: a starter project for a user's own regression suite.

It writes a small MJCF of the user's (a copy of the shipped mass-spring-damper, to be
replaced by theirs), a scenario on it (boundary-layer SMC with a first-order UDE against
a matched disturbance, with checks and a ``[robustness]`` worst case), a
``pyproject.toml`` that configures the pytest plugin (``[tool.smc-mj]``), a README with
a CI snippet, and the scenario's golden bands (measured now, as ``smc-mj golden
--update``). ``pytest`` inside the directory then runs the scenario as tests.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from smc_mj.errors import OutputError

SCENARIO = """\
# A boundary-layer SMC with a first-order UDE on robot.xml (a copy of smc_mj's
# mass-spring-damper: replace it by your model and the view below by its joints and
# actuators). The nominal (A, B) comes from MuJoCo's linearisation at the operating point.
description = "robot: boundary-layer SMC with a first-order UDE against a matched disturbance"
model = "../models/robot.xml"
view = "state"
x0 = [1.0, 0.0]
duration = 3.0
control_period = 1e-3
seed = 0

[mjcf]
joints = ["x"]
actuators = ["force"]

[controller]
type = "boundary_layer"
s = [4.0, 1.0]
k = 5.0
rho = 20.0
eps = 0.02
ude = { tau = 0.01, order = 1 }

[[perturbations]]
target = "joint_stiffness"
name = "x"
scale = 1.0

[[disturbances]]
channel = "matched"
target = "force"
label = "load"
signal = { type = "sine", amplitude = 2.0, frequency = 6.283185307179586 }

[metrics]
window = [1.0, 3.0]
checks = ["rms_sigma < 2e-2", "within_limits"]

# one more test: the worst case over eight spring stiffnesses
[robustness]
vary = ["perturbations.0.scale=uniform(0.5,3.0)"]
samples = 8
seed = 0
worst_case = ["rms_sigma < 2e-2"]
"""

PYPROJECT = """\
# smc_mj's pytest plugin runs every scenario under `scenarios` as tests, against the golden
# bands in `golden_dir` (`smc-mj golden --update` or `pytest --smc-update-golden` rewrites them).
[tool.smc-mj]
scenarios = ["scenarios"]
golden_dir = "golden"
# seeds = [101, 102, 103]  # the seeds a noisy scenario's seed-to-seed spread is measured over

[tool.pytest.ini_options]
testpaths = ["scenarios"]
"""

README = """\
# My sliding-mode regression suite

Made by `smc-mj init`. Each file in `scenarios/` is a test: its `[metrics] checks` must
hold and its metrics must stay inside their golden bands (`golden/`); a `[robustness]`
table adds one test over the worst case of a sample.

```bash
pip install smc_mj pytest          # pytest-xdist too, for -n
pytest                             # every scenario; -k NAME selects, -n 2 parallel
pytest --junitxml=results.xml      # for CI
smc-mj golden --update             # measure the bands again after an intended change
smc-mj run scenarios/robot_smc_ude.toml --render    # plots and a video of one run
```

## CI (GitHub Actions)

```yaml
name: smc
on: [push, pull_request]
jobs:
  scenarios:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with: {python-version: "3.11"}
      - run: pip install smc_mj pytest pytest-xdist
      - run: MUJOCO_GL=egl pytest -n 2 --junitxml=results.xml
```
"""


def write_starter(directory: Path, *, force: bool = False, workers: int = 0) -> list[Path]:
    """Write the starter project into ``directory`` (refused when it holds anything,
    unless ``force``) and measure its golden bands; the files written."""
    from smc_mj.plants.mujoco_plant import MODELS_DIR
    from smc_mj.studies import golden

    d = Path(directory)
    if d.exists() and not d.is_dir():
        raise OutputError(f"init {d}: is a file; give a directory")
    if d.exists() and any(d.iterdir()) and not force:
        raise OutputError(f"init {d}: is not empty; give a new directory, or --force to write into it")
    (d / "models").mkdir(parents=True, exist_ok=True)
    (d / "scenarios").mkdir(exist_ok=True)
    out = []
    shutil.copy(MODELS_DIR / "msd.xml", d / "models" / "robot.xml")
    shutil.copy(MODELS_DIR / "common.xml", d / "models" / "common.xml")  # robot.xml includes it
    out += [d / "models" / "robot.xml", d / "models" / "common.xml"]
    for rel, text in (("scenarios/robot_smc_ude.toml", SCENARIO), ("pyproject.toml", PYPROJECT), ("README.md", README)):
        (d / rel).write_text(text)
        out.append(d / rel)
    _, path = golden.update(str(d / "scenarios" / "robot_smc_ude.toml"), workers=workers, directory=d / "golden")
    return [*out, path]
