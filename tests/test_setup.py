"""The setup command: creates the venv when missing, reuses a good one, rebuilds a broken one."""

import shutil
import subprocess

import pytest

from conftest import ROOT


@pytest.fixture
def tiny_repo(tmp_path):
    """A copy of the setup script with a one-package requirements file, so the test installs in seconds."""
    (tmp_path / "scripts").mkdir()
    (tmp_path / "requirements").mkdir()
    shutil.copy(ROOT / "scripts" / "setup.sh", tmp_path / "scripts" / "setup.sh")
    (tmp_path / "requirements" / "blender-5.0.txt").write_text("six==1.16.0\n")
    return tmp_path


def setup(repo):
    env = {"PATH": "/usr/local/bin:/usr/bin:/bin", "PELT_SETUP_CHECK": "import six", "HOME": str(repo)}
    r = subprocess.run(["bash", str(repo / "scripts" / "setup.sh"), "5.0"], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    return r


def test_setup_creates_reuses_and_repairs(tiny_repo):
    venv = tiny_repo / ".venv"
    first = setup(tiny_repo)
    assert first.stdout.strip() == str(venv) and "building" in first.stderr
    assert (venv / ".pelt-ready").exists()
    again = setup(tiny_repo)
    assert "building" not in again.stderr          # a good venv is reused as it is
    (venv / ".pelt-ready").unlink()                # an install that never finished: no marker
    assert "building" in setup(tiny_repo).stderr
    shutil.rmtree(venv / "lib")                    # a venv whose packages are gone
    assert "building" in setup(tiny_repo).stderr
    (tiny_repo / "requirements" / "blender-5.0.txt").write_text("six==1.17.0\n")   # pins changed
    assert "building" in setup(tiny_repo).stderr
    r = subprocess.run(["bash", str(tiny_repo / "scripts" / "setup.sh"), "3.6"], capture_output=True, text=True)
    assert r.returncode == 2 and "unknown Blender line" in r.stderr
