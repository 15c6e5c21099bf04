"""Pelt as a Blender extension: built and validated by Blender's tool, installed from its zip."""

import subprocess
import sys
import tomllib
import zipfile

import pytest

from conftest import EXTENSION_MODULE, ROOT, extension_tool


def test_manifest():
    m = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    assert m["schema_version"] == "1.0.0" and m["id"] == "pelt" and m["name"] == "Pelt" and m["type"] == "add-on"
    assert m["blender_version_min"] == "4.5.0"
    assert m["license"] == ["SPDX:GPL-3.0-or-later"]
    assert len(m["tagline"]) <= 64 and m["tagline"][-1].isalnum()
    assert "permissions" not in m


def test_validate_source_and_zip(pelt_zip):
    for target in (ROOT, pelt_zip):
        r = subprocess.run([sys.executable, extension_tool(), "validate", str(target)], capture_output=True, text=True)
        assert r.returncode == 0, r.stdout + r.stderr


def test_zip_holds_only_what_blender_needs(pelt_zip):
    names = zipfile.ZipFile(pelt_zip).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names and "furgen/presets.json" in names
    for name in names:
        top = name.split("/")[0]
        assert top in ("blender_manifest.toml", "__init__.py", "attributes.py", "compat.py", "settings.py", "addon", "furgen", "shaders"), name
        assert "__pycache__" not in name and not name.endswith((".pyc", ".blend1", ".zip"))


def test_older_blender_is_refused_by_manifest(pelt_zip, tmp_path):
    r = subprocess.run([sys.executable, extension_tool(), "install-files", "--local-dir", str(tmp_path),
                        "--blender-version", "4.4.0", str(pelt_zip)], capture_output=True, text=True)
    assert "4.5.0" in r.stdout + r.stderr and not (tmp_path / "pelt").exists()
    r = subprocess.run([sys.executable, extension_tool(), "install-files", "--local-dir", str(tmp_path),
                        "--blender-version", "4.5.0", str(pelt_zip)], capture_output=True, text=True)
    assert (tmp_path / "pelt" / "blender_manifest.toml").exists(), r.stdout + r.stderr


def _footprint():
    import bpy
    classes = sorted(n for n in dir(bpy.types) if n.startswith("PELT_"))
    handlers = sorted(getattr(h, "__name__", repr(h)) for lst in (bpy.app.handlers.depsgraph_update_post,
                      bpy.app.handlers.load_post, bpy.app.handlers.render_init, bpy.app.handlers.save_pre) for h in lst)
    ops = sorted(n for n in dir(bpy.ops.pelt))
    return classes, handlers, ops, hasattr(bpy.types.Object, "pelt"), bpy.app.timers.is_registered


def test_enable_disable_enable_leaves_nothing_stale(blender):
    import addon_utils
    import bpy
    classes, handlers, ops, has_prop, _ = _footprint()
    assert "PELT_OT_add_fur" in classes and has_prop and "add_fur" in ops
    assert handlers.count("pelt_depsgraph_changed") == 1 and handlers.count("pelt_scan_stale_shots") == 2   # render_init, save_pre
    addon_utils.disable(EXTENSION_MODULE, default_set=True)
    c2, h2, _ops2, p2, _ = _footprint()
    assert c2 == [] and not any(h.startswith("pelt_") for h in h2) and not p2
    assert not hasattr(bpy.types, "PELT_OT_add_fur")
    addon_utils.enable(EXTENSION_MODULE, default_set=True)
    c3, h3, o3, p3, _ = _footprint()
    assert (c3, h3, o3, p3) == (classes, handlers, ops, has_prop)


def test_installed_from_zip_not_source(blender):
    assert "user_default" in blender.__name__
    assert not blender.__file__.startswith(str(ROOT))


def test_compat_names_the_engine(blender):
    import bpy
    expected = "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"
    assert blender.compat.EEVEE == expected
    scene = bpy.context.scene
    scene.render.engine = blender.compat.EEVEE
    assert scene.render.engine == blender.compat.EEVEE   # an unknown engine id would raise here
    other = "BLENDER_EEVEE_NEXT" if expected == "BLENDER_EEVEE" else "BLENDER_EEVEE"
    with pytest.raises(TypeError):
        scene.render.engine = other
