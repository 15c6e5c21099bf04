"""The scene world's light as the fur needs it: its dominant lights (:mod:`furgen.environment`), fed to
the lights group like lamps for the sheen, and the ambient irradiance they leave, which hair volumes
scatter more of than a lamp's (see materials.AMBIENT_GAIN). Both are found once when the world changes.

Read: the active world output's Background (directly) and its Strength, with either an Environment
Texture on its Color (and the rotation of a Mapping node on the texture's vector, if there is one) or
a plain Color. Anything else (a sky texture, mixed backgrounds, a driven rotation, a linked strength)
gives neither: the world still lights the fur through the renderer, as a lamp's light does.
"""

from __future__ import annotations

import numpy as np

from ..furgen.environment import rotate_ambient, uniform_ambient, world_light


def _linked(socket):
    return socket.links[0].from_node if socket.is_linked else None


def _background(scene):
    """The world's Background node feeding its active output, with an unlinked Strength, or None."""
    world = scene.world
    tree = world.node_tree if world is not None else None
    if tree is None or (hasattr(world, "use_nodes") and not world.use_nodes):
        return None
    outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"]
    out = next((n for n in outputs if n.is_active_output), outputs[0] if outputs else None)
    background = _linked(out.inputs["Surface"]) if out is not None else None
    if background is None or background.bl_idname != "ShaderNodeBackground" or background.inputs["Strength"].is_linked:
        return None
    return background


def plain(scene):
    """The linear RGB radiance of a plain-colour world (its Background's own Color times Strength), or None."""
    background = _background(scene)
    if background is None or background.inputs["Color"].is_linked:
        return None
    strength = float(background.inputs["Strength"].default_value)
    return tuple(max(float(c), 0.0) * max(strength, 0.0) for c in background.inputs["Color"].default_value[:3])


def environment(scene):
    """(image, strength, rotation matrix) of the world's environment texture, or None."""
    background = _background(scene)
    if background is None:
        return None
    texture = _linked(background.inputs["Color"])
    if texture is None or texture.bl_idname != "ShaderNodeTexEnvironment" or texture.image is None:
        return None
    if texture.image.size[0] < 2 or texture.image.size[1] < 2:
        return None
    from mathutils import Matrix
    rotation = Matrix.Identity(3)
    mapping = _linked(texture.inputs["Vector"])
    if mapping is not None and mapping.bl_idname == "ShaderNodeMapping" and not mapping.inputs["Rotation"].is_linked:
        from mathutils import Euler
        rotation = Euler(mapping.inputs["Rotation"].default_value).to_matrix()
    return texture.image, float(background.inputs["Strength"].default_value), rotation


def key(scene) -> str:
    """What the world's light depends on (no pixels read)."""
    env = environment(scene)
    if env is None:
        colour = plain(scene)
        return "" if colour is None else "plain:" + ",".join(f"{c:.5g}" for c in colour)
    image, strength, rotation = env
    turn = ",".join(f"{x:.4f}" for row in rotation for x in row)
    return f"{image.name}:{image.filepath}:{tuple(image.size)}:{strength:.5g}:{turn}"


def light(scene):
    """The world's dominant lights, [(direction towards the light, RGB irradiance)], and the ambient
    irradiance they leave (coefficients of furgen.environment.irradiance), in world space; None for the
    ambient of a world this cannot read."""
    env = environment(scene)
    if env is None:
        colour = plain(scene)
        return [], (None if colour is None else uniform_ambient(colour))
    image, strength, rotation = env
    if strength <= 0.0:
        return [], uniform_ambient((0.0, 0.0, 0.0))
    w, h = image.size
    pixels = np.empty(w * h * image.channels, np.float32)   # (bpy reads no part of an image: one float32
    image.pixels.foreach_get(pixels)                          # copy, the size of Blender's own; no more)
    rgb = pixels.reshape(h, w, image.channels)[..., :3]
    # byte images read display-encoded; decoded (like the rest, a band at a time) inside world_light
    lights, ambient = world_light(rgb, srgb=not image.is_float and image.colorspace_settings.name == "sRGB")
    # the texture is looked up at R d: a light found at texture direction t lies at R^T t
    turn = np.array(rotation, dtype=np.float64)
    return ([(turn.T @ d, e * strength) for d, e in lights],
            rotate_ambient(ambient * strength, turn.T))


def lights(scene):
    """The world's dominant lights: [(direction towards the light, RGB irradiance)], in world space."""
    return light(scene)[0]
