import os

# MuJoCo reads MUJOCO_GL when it is first imported: headless EGL for every test that
# renders, whichever test module imports mujoco first (as `hexcpg sim`/`demo` do).
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(20160801)


@pytest.fixture(autouse=True)
def _run_in_a_temporary_directory(tmp_path, monkeypatch):
    """Tests never write into the working tree (MuJoCo writes MUJOCO_LOG.TXT into the cwd)."""
    monkeypatch.chdir(tmp_path)
