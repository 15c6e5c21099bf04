"""Rebuilding what a coat's settings need, and only that: the textures when their key changed, the
lookup texture and lights when shininess did, the materials and groups when what they point to did,
then the inputs, shadows and shot. In steps (a generator), so the live rebake can run one a timer tick."""

from __future__ import annotations

from ... import furgen
from ...shaders import materials as M
from . import shot, sync, textures as T, variants as VR
from .owners import drop_orphans, owned, textures_of, uid
from .params import check_texture_memory, look_of, params_of, texture_key


def build_steps(context, fur, force=False):
    """(Re)generate what the coat's settings need. A generator yielding progress in [0, 1] between
    steps; it checks every setting before it changes anything (ValueError names a bad one), and
    returns the FurGen textures if it made any. ``force`` rebakes everything (Bake Textures)."""
    s = fur.pelt
    params = params_of(s)   # ValueError names a bad setting: nothing has changed yet
    variant_plan, axes, reads = VR.plan(fur, params)   # Surface Maps: PeltError if one cannot be read
    check_texture_memory(params, sets=variant_plan.count)
    if force:
        s.texture_key = s.lut_key = s.material_key = ""
    yield 0.05
    before = owned(fur)
    tex = None
    VR.apply(fur, variant_plan, reads)
    key = texture_key(fur, params, variant_plan)
    if not T.textures_current(fur, key):
        tex = yield from T.texture_steps(fur, params, key, variant_plan, axes)
        yield 0.8
    T.build_lut(fur, context.scene)
    yield 0.85
    yield from furgen.scaled(T.material_steps(fur), 0.85, 0.9)
    yield 0.9
    s.texture_bytes = T.texture_bytes(fur)
    M.apply_look(fur, look_of(s))
    sync.camera_drivers(fur, context.scene)
    sync.shadows(fur)   # and the geometry inputs, the proxy's with them
    yield 0.95
    sync.cycles_bounces(context.scene, fur)
    drop_orphans(before)
    shot.scan_shot(context.scene, [fur])
    s.bake_error = ""
    yield 1.0
    return tex


def build(context, fur, progress=None, force=False):
    """Run :func:`build_steps` to the end at once; returns the FurGen textures if it made any."""
    return furgen.run_steps(build_steps(context, fur, force=force), progress)


def restore_pixels(context, fur) -> bool:
    """After undo or redo: Blender put the settings back but not the images' pixels. Rebake what was
    baked for other settings than the coat now holds. True if anything was rebaked."""
    s = fur.pelt
    if s.color_image is None or not s.shell_images:   # redone before its first bake had finished
        build(context, fur)
        return True
    stale_textures = any(T.PIXELS.get(uid(im), s.texture_key) != s.texture_key for im in textures_of(fur))
    stale_lut = s.lut is not None and T.PIXELS.get(uid(s.lut), s.lut_key) != s.lut_key
    if not (stale_textures or stale_lut):
        return False
    if stale_textures:
        s.texture_key = ""
    if stale_lut:
        s.lut_key = ""
    build(context, fur)
    return True
