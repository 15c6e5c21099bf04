"""Pelt built by Blender's own extension tool and installed from its zip into a throw-away user folder
(as a user installs it), the demo's bear written to a scratch file, and a coat's evaluation timed."""

from __future__ import annotations

import glob
import importlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# before bpy is imported: nothing may touch the user's own Blender configuration
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="pelt-bench-"))


def extension_tool():
    """Blender's own extension CLI, shipped inside the bpy wheel."""
    for p in sys.path:
        found = glob.glob(os.path.join(p, "bpy", "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py"))
        if found:
            return found[0]
    raise RuntimeError("blender_ext.py not found: is the bpy wheel installed?")


def build_zip(out=None) -> Path:
    """The extension built from this checkout by Blender's tool, as a user would download it."""
    out = Path(out or tempfile.mkdtemp(prefix="pelt-dist-"))
    subprocess.run([sys.executable, extension_tool(), "build", "--source-dir", str(ROOT), "--output-dir", str(out)],
                   check=True, capture_output=True)
    return next(out.glob("pelt-*.zip"))


def install():
    """Pelt installed from its zip into this process's user folder and enabled; its module."""
    import bpy
    bpy.ops.extensions.package_install_files(filepath=str(build_zip()), repo="user_default", enable_on_install=True)
    return importlib.import_module("bl_ext.user_default.pelt")


def demo_file(*flags: str) -> str:
    """Run scripts/demo.py with ``flags`` into a scratch folder; the path of its bear.blend."""
    out = Path(tempfile.mkdtemp(prefix="pelt-demo-"))
    subprocess.run([sys.executable, str(ROOT / "scripts" / "demo.py"), *flags, "--out", str(out)], check=True, capture_output=True)
    return str(out / "bear.blend")


def evaluate(obj, repeat=3):
    """Median seconds to re-evaluate ``obj``, and its evaluated size (mesh vertices or curve points)."""
    import bpy
    import numpy as np
    dg = bpy.context.evaluated_depsgraph_get()
    times = []
    for _ in range(repeat):
        obj.update_tag()
        t = time.perf_counter()
        dg.update()
        data = obj.evaluated_get(dg).data
        n = len(data.vertices) if obj.type == "MESH" else len(data.points)
        times.append(time.perf_counter() - t)
    return float(np.median(times)), n
