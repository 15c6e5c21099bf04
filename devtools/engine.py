"""The engine side, for tests and benchmarks only: Khronos' glTF-Validator and three.js in headless
Chromium (engines/three: its npm packages pinned in package-lock.json, Debian's chromium), driven from
Python. Nothing here is part of the extension. A machine without these tools fails loudly: the suite
never skips the engine tests (scripts/engine_setup.sh installs them)."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from .glb import to_gltf_axes

ENGINE = Path(__file__).resolve().parents[1] / "engines" / "three"
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")


def require():
    """Fail with what is missing (the test run must not pass without the engine tests)."""
    missing = []
    if shutil.which("node") is None:
        missing.append("node (Debian's nodejs)")
    if not (ENGINE / "node_modules" / "three").is_dir() or not (ENGINE / "node_modules" / "playwright-core").is_dir():
        missing.append(f"the npm packages of {ENGINE} (npm ci there)")
    if not os.access(CHROMIUM, os.X_OK):
        missing.append(f"{CHROMIUM} (Debian's chromium)")
    if missing:
        raise RuntimeError("the engine tests need " + ", ".join(missing) + ": run scripts/engine_setup.sh")


def _node(script, *args, timeout=600):
    require()
    done = subprocess.run(["node", str(ENGINE / "harness" / script), *map(str, args)], cwd=ENGINE,
                          capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        raise RuntimeError(f"{script} failed ({done.returncode}):\n{done.stderr[-4000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def validate(*paths):
    """glTF-Validator's summary of each file: [{"errors", "warnings", "infos", "messages"}]."""
    return _node("validate.mjs", *paths)


def camera(scene):
    """The scene camera as the harness takes it (square renders: the fit angle is the vertical one)."""
    import bpy
    from mathutils import Matrix
    bpy.context.view_layer.update()   # matrix_world as the render sees it
    cam = scene.camera
    turn = Matrix(((1, 0, 0), (0, 0, 1), (0, -1, 0)))   # Blender's world to glTF's
    q = (turn @ cam.matrix_world.to_3x3().normalized()).to_quaternion()
    return {"position": to_gltf_axes(cam.matrix_world.translation), "quaternion": [q.x, q.y, q.z, q.w],
            "yfov_degrees": math.degrees(cam.data.angle), "near": cam.data.clip_start, "far": cam.data.clip_end}


def lights(scene, fill=0.0):
    """The scene's suns as three.js directional lights (their W/m^2 as its intensity: both engines
    divide a diffuse albedo by pi), and a hemisphere light of ``fill`` if given."""
    import bpy
    bpy.context.view_layer.update()
    out = []
    for o in scene.objects:
        if o.type == "LIGHT" and o.data.type == "SUN" and not o.hide_render:
            out.append({"type": "directional", "direction": to_gltf_axes(o.matrix_world.col[2][:3]),
                        "color": list(o.data.color), "intensity": float(o.data.energy)})
    if fill > 0:
        out.append({"type": "hemisphere", "sky": [1, 1, 1], "ground": [0.3, 0.3, 0.3], "intensity": fill})
    return out


def render(jobs):
    """Render jobs in one browser: each {"glb": path, "size", "camera", "lights", "module": bool,
    "options": {...}, "hide": [node names], "frames": n}. Returns [(RGBA float array, row 0 at the
    bottom as Blender's, info)], info holding draw "calls", "frameMs", "textures", "bytes", "errors"."""
    from PIL import Image
    work = Path(tempfile.mkdtemp(prefix="pelt-three-"))
    prepared = []
    for i, job in enumerate(jobs):
        glb = Path(job["glb"])
        prepared.append({**job, "dir": str(glb.parent), "glb": glb.name, "out": str(work / f"{i}.png")})
    (work / "jobs.json").write_text(json.dumps(prepared))
    infos = _node("render.mjs", work / "jobs.json")
    out = []
    for job, info in zip(prepared, infos):
        rgba = np.asarray(Image.open(job["out"]).convert("RGBA"), np.float32)[::-1] / 255.0
        out.append((np.ascontiguousarray(rgba), info))
    shutil.rmtree(work, ignore_errors=True)
    return out
