"""Test harness. Pure-numpy tests need nothing; Blender tests get Pelt installed from its built zip
(as a user installs it) into a throw-away user folder, and factory settings around every test."""

import os
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # furgen is also a top-level package: python -m furgen, bpy-free tests

# Must be set before bpy is first imported, so nothing touches the real user configuration.
_USER = tempfile.mkdtemp(prefix="pelt-user-")
os.environ["BLENDER_USER_RESOURCES"] = _USER


def pytest_configure(config):
    config.addinivalue_line("markers", "render: renders an image with EEVEE or Cycles (64-128 px, few samples)")
