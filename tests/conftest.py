"""Import smc_mj before any test module imports mujoco, so that MUJOCO_GL (EGL, then
OSMesa) is chosen before mujoco picks its GL backend (see smc_mj/outputs/gl.py).

The session also guards the tracked tree: no test may write into ``scenarios/``,
``models/``, ``tests/golden/`` or any other tracked path (tests write under their
``tmp_path``); a changed or new file there fails the run at teardown.
"""

import hashlib
import subprocess
from pathlib import Path

import pytest

import smc_mj  # noqa: F401

ROOT = Path(__file__).resolve().parents[1]


def _tracked_state():
    try:
        files = (
            subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True)
            .stdout.decode()
            .split("\0")
        )
        untracked = (
            subprocess.run(
                ["git", "ls-files", "-z", "--others", "--exclude-standard"], cwd=ROOT, capture_output=True, check=True
            )
            .stdout.decode()
            .split("\0")
        )
    except (OSError, subprocess.CalledProcessError):
        return None  # not a git checkout (an installed copy): nothing to guard
    state = {}
    for f in filter(None, files):
        p = ROOT / f
        state[f] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None
    return state, set(filter(None, untracked))


@pytest.fixture(scope="session", autouse=True)
def tracked_tree_is_left_alone():
    before = _tracked_state()
    yield
    after = _tracked_state()
    if before is None or after is None:
        return
    changed = sorted(f for f in before[0] if before[0][f] != after[0].get(f))
    new = sorted(after[1] - before[1])
    assert not changed and not new, f"tests wrote into the tracked tree: {changed + new}"
