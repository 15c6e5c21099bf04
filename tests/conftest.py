"""Test harness. Pure-numpy tests need nothing; Blender tests get Pelt installed from its built zip
(as a user installs it) into a throw-away user folder, and factory settings around every test."""

import os
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # furgen and devtools are top-level packages too: bpy-free tests, shared helpers

# Must be set before bpy is first imported, so nothing touches the real user configuration.
_USER = tempfile.mkdtemp(prefix="pelt-user-")
os.environ["BLENDER_USER_RESOURCES"] = _USER

from devtools.blender import build_zip, extension_tool  # noqa: E402,F401  (after the user folder is set)
from devtools.scenes import EXTENSION_MODULE  # noqa: E402


def pytest_configure(config):
    config.addinivalue_line("markers", "render: renders an image with EEVEE or Cycles (64-128 px, few samples)")


@pytest.fixture(scope="session")
def pelt_zip(tmp_path_factory):
    """The extension built from this checkout by Blender's tool, as a user would download it."""
    return build_zip(tmp_path_factory.mktemp("dist"))


def _enable():
    import addon_utils
    import bpy
    if EXTENSION_MODULE not in bpy.context.preferences.addons:
        addon_utils.enable(EXTENSION_MODULE, default_set=True, handle_error=None)


@pytest.fixture(scope="session")
def pelt(pelt_zip):
    """Pelt installed from its zip into a throw-away user folder and enabled, like a user does it."""
    import importlib
    import bpy
    result = bpy.ops.extensions.package_install_files(filepath=str(pelt_zip), repo="user_default", enable_on_install=True)
    assert result == {"FINISHED"}
    module = importlib.import_module(EXTENSION_MODULE)
    assert os.path.realpath(module.__file__).startswith(os.path.realpath(_USER)), "Pelt must run from the installed zip"
    return module


@pytest.fixture
def blender(pelt):
    """Factory settings around every Blender test (Pelt re-enabled, as a user's preferences would keep it)."""
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=False)
    _enable()
    yield pelt
    bpy.ops.wm.read_factory_settings(use_empty=True)
    _enable()
