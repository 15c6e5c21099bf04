"""EEVEE-first node materials for shells and fins, and the lights group that carries the sheen."""

from __future__ import annotations

import math

import bpy

from .. import compat
from . import attributes as A
from .nodetree import Tree, add_driver, interface

SHADING_NAME = "Pelt Fur Shading"
SHADING_VERSION = 4

# Material parameters, described once: (group input, property name, default)
SETTINGS = [
    ("Root Color", "root_color", (0.06, 0.035, 0.02, 1.0)),
    ("Tip Color", "tip_color", (0.42, 0.27, 0.14, 1.0)),
    ("Self Shadow", "self_shadow", 0.35),
    ("Sheen Strength", "sheen_strength", 0.6),
    ("Shell Fade Angle", "shell_fade_angle", math.radians(12.0)),
    ("Fin Fade Angle", "fin_fade_angle", math.radians(25.0)),
]


def shading_group():
    """Shared by every fur material: coverage, fades, colour, EEVEE diffuse + sheen, transparency."""
    tree = bpy.data.node_groups.get(SHADING_NAME)
    if tree is not None and tree.get("pelt_version") == SHADING_VERSION:
        return tree
    tree = tree or bpy.data.node_groups.new(SHADING_NAME, "ShaderNodeTree")
    interface(tree, [
        ("Shader", "OUTPUT", "NodeSocketShader", {}),
        ("Coverage", "INPUT", "NodeSocketFloat", {"default_value": 1.0}),
        ("Height", "INPUT", "NodeSocketFloat", {"default_value": 0.0}),
        ("Brightness", "INPUT", "NodeSocketFloat", {"default_value": 1.0}),
        ("Base Normal", "INPUT", "NodeSocketVector", {}),
        ("Density", "INPUT", "NodeSocketFloat", {"default_value": 1.0}),
        ("Sheen", "INPUT", "NodeSocketColor", {"default_value": (0, 0, 0, 1)}),
        ("Is Fin", "INPUT", "NodeSocketFloat", {"default_value": 0.0}),
        ("Root Color", "INPUT", "NodeSocketColor", {"default_value": SETTINGS[0][2]}),
        ("Tip Color", "INPUT", "NodeSocketColor", {"default_value": SETTINGS[1][2]}),
        ("Self Shadow", "INPUT", "NodeSocketFloat", {"default_value": 0.35, "min_value": 0.0, "max_value": 1.0}),
        ("Sheen Strength", "INPUT", "NodeSocketFloat", {"default_value": 0.6, "min_value": 0.0}),
        ("Shell Fade Angle", "INPUT", "NodeSocketFloat", {"default_value": SETTINGS[4][2], "subtype": "ANGLE"}),
        ("Fin Fade Angle", "INPUT", "NodeSocketFloat", {"default_value": SETTINGS[5][2], "subtype": "ANGLE"}),
    ])
    t = Tree(tree)
    gi = t.node("NodeGroupInput")
    I = gi.outputs  # noqa: E741
    geom = t.node("ShaderNodeNewGeometry")
    # how squarely the skin faces the viewer: 1 face-on, 0 edge-on
    facing = t.math("ABSOLUTE", t.vmath("DOT_PRODUCT", t.vmath("NORMALIZE", I["Base Normal"]), geom.outputs["Incoming"], out="Value"))
    shell_fade = t.math("DIVIDE", facing, t.math("MAXIMUM", t.math("SINE", I["Shell Fade Angle"]), 1e-4), clamp=True)
    fin_show = t.math("SUBTRACT", 1.0, t.math("DIVIDE", facing, t.math("MAXIMUM", t.math("SINE", I["Fin Fade Angle"]), 1e-4), clamp=True), clamp=True)
    fade = t.node("ShaderNodeMix", data_type="FLOAT")
    t.set(fade.inputs["Factor"], I["Is Fin"])
    t.set(fade.inputs["A"], shell_fade)
    t.set(fade.inputs["B"], fin_show)
    alpha = t.math("MULTIPLY", t.math("MULTIPLY", I["Coverage"], fade.outputs["Result"]), I["Density"], clamp=True)
    # colour: root to tip, per-hair brightness, darker towards the roots in place of self-shadowing
    shade = t.node("ShaderNodeMix", data_type="FLOAT")
    t.set(shade.inputs["Factor"], I["Height"])
    t.set(shade.inputs["A"], I["Self Shadow"])
    t.set(shade.inputs["B"], 1.0)
    lerp = t.node("ShaderNodeMix", data_type="RGBA", blend_type="MIX")
    t.set(lerp.inputs["Factor"], I["Height"])
    t.set(lerp.inputs[6], I["Root Color"])
    t.set(lerp.inputs[7], I["Tip Color"])
    dim = t.math("MULTIPLY", I["Brightness"], shade.outputs["Result"])
    color = t.vmath("SCALE", lerp.outputs[2], scale=dim)
    diffuse = t.node("ShaderNodeBsdfDiffuse")
    t.link(color, diffuse.inputs["Color"])
    # shade with the skin's normal: a fin card lit by its own normal would flash as it turns to the light
    t.link(t.vmath("NORMALIZE", I["Base Normal"]), diffuse.inputs["Normal"])
    # 1 / pi as in a diffuse BSDF, so a sun of strength E gives sheen and diffuse on the same scale
    sheen = t.vmath("SCALE", I["Sheen"], scale=t.math("MULTIPLY", t.math("MULTIPLY", I["Sheen Strength"], 1.0 / math.pi), shade.outputs["Result"]))
    emit = t.node("ShaderNodeEmission")
    t.link(sheen, emit.inputs["Color"])
    add = t.node("ShaderNodeAddShader")
    t.link(diffuse.outputs[0], add.inputs[0])
    t.link(emit.outputs[0], add.inputs[1])
    mix = t.node("ShaderNodeMixShader")
    t.link(alpha, mix.inputs["Fac"])
    t.link(t.node("ShaderNodeBsdfTransparent").outputs[0], mix.inputs[1])
    t.link(add.outputs[0], mix.inputs[2])
    t.link(mix.outputs[0], t.node("NodeGroupOutput").inputs["Shader"])
    tree["pelt_version"] = SHADING_VERSION
    return tree


def scene_lights(scene):
    """Lights the fur reacts to: every light object in the scene, in a stable order."""
    return sorted((o for o in scene.objects if o.type == "LIGHT"), key=lambda o: o.name)


def lights_key(scene) -> str:
    return "|".join(f"{o.name}:{o.data.type}" for o in scene_lights(scene))


def lights_group(name: str, lut_image, scene):
    """Sum over the scene's lights of the lookup texture's sheen, each light's direction, colour and
    strength carried by drivers that are simple expressions (they run with auto-run scripts off)."""
    tree = bpy.data.node_groups.get(name) or bpy.data.node_groups.new(name, "ShaderNodeTree")
    if tree.animation_data:
        tree.animation_data_clear()
    interface(tree, [
        ("Sheen", "OUTPUT", "NodeSocketColor", {}),
        ("Tangent", "INPUT", "NodeSocketVector", {}),
        ("Normal", "INPUT", "NodeSocketVector", {}),
    ])
    t = Tree(tree)
    gi = t.node("NodeGroupInput")
    geom = t.node("ShaderNodeNewGeometry")
    tangent = t.vmath("NORMALIZE", gi.outputs["Tangent"])
    normal = t.vmath("NORMALIZE", gi.outputs["Normal"])
    v = t.vmath("DOT_PRODUCT", tangent, geom.outputs["Incoming"], out="Value")
    y = t.math("MULTIPLY_ADD", v, 0.5, 0.5)
    total = None
    tree.animation_data_create()
    for light in scene_lights(scene):
        sun = light.data.type == "SUN"
        where = t.node("ShaderNodeCombineXYZ", label=f"{light.name} {'direction' if sun else 'position'}")
        col = t.node("ShaderNodeCombineXYZ", label=f"{light.name} colour")
        power = t.node("ShaderNodeValue", label=f"{light.name} strength")
        for i in range(3):
            # RNA indexes matrices column-major: column 2 is the light's +Z axis, column 3 its position
            add_driver(tree, where.inputs[i].path_from_id("default_value"),
                       [("v", "OBJECT", light, f"matrix_world[{2 if sun else 3}][{i}]")])
            add_driver(tree, col.inputs[i].path_from_id("default_value"), [("v", "OBJECT", light, f"data.color[{i}]")])
        add_driver(tree, power.outputs[0].path_from_id("default_value"),
                   [("e", "OBJECT", light, "data.energy"), ("h", "OBJECT", light, "hide_render")], "e * (1 - h)")
        if sun:
            to_light = t.vmath("NORMALIZE", where.outputs[0])
            strength = power.outputs[0]
        else:
            offset = t.vmath("SUBTRACT", where.outputs[0], geom.outputs["Position"])
            to_light = t.vmath("NORMALIZE", offset)
            d2 = t.math("MAXIMUM", t.vmath("DOT_PRODUCT", offset, offset, out="Value"), 1e-6)
            # Blender's point lights: radiant intensity P / (4 pi), and its extra 1 / pi
            strength = t.math("DIVIDE", power.outputs[0], t.math("MULTIPLY", d2, 4 * math.pi * math.pi))
        u = t.vmath("DOT_PRODUCT", tangent, to_light, out="Value")
        uv = t.node("ShaderNodeCombineXYZ")
        t.link(t.math("MULTIPLY_ADD", u, 0.5, 0.5), uv.inputs["X"])
        t.link(y, uv.inputs["Y"])
        lut = t.node("ShaderNodeTexImage", image=lut_image, interpolation="Linear", extension="EXTEND")
        t.link(uv.outputs[0], lut.inputs["Vector"])
        rgb = t.node("ShaderNodeSeparateColor")
        t.link(lut.outputs["Color"], rgb.inputs[0])
        lobe = t.math("MULTIPLY_ADD", rgb.outputs[2], 0.5, rgb.outputs[1])   # primary + half the secondary
        # no sheen on the unlit side (soft terminator), then light colour and strength
        lit = t.math("DIVIDE", t.math("ADD", t.vmath("DOT_PRODUCT", normal, to_light, out="Value"), 0.25), 1.25, clamp=True)
        term = t.vmath("SCALE", col.outputs[0], scale=t.math("MULTIPLY", t.math("MULTIPLY", lobe, lit), strength))
        total = term if total is None else t.vmath("ADD", total, term)
    out = t.node("NodeGroupOutput")
    if total is not None:
        t.link(total, out.inputs["Sheen"])
    tree["pelt_lights_key"] = lights_key(scene)
    return tree


def _material(name):
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.use_nodes = True
    compat.set_dithered(mat)
    mat.use_backface_culling = False
    return mat


def _common(t: Tree, lights, settings):
    """Attribute nodes, the lights group and the shading group every fur material shares."""
    def attr(name):
        return t.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=name)

    height = attr(A.HEIGHT).outputs["Fac"]
    density = attr(A.DENSITY).outputs["Fac"]
    to_world_n = t.node("ShaderNodeVectorTransform", vector_type="NORMAL", convert_from="OBJECT", convert_to="WORLD")
    t.link(attr(A.BASE_NORMAL).outputs["Vector"], to_world_n.inputs[0])
    to_world_t = t.node("ShaderNodeVectorTransform", vector_type="VECTOR", convert_from="OBJECT", convert_to="WORLD")
    t.link(attr(A.TANGENT).outputs["Vector"], to_world_t.inputs[0])
    sheen = t.node("ShaderNodeGroup", node_tree=lights, label="Pelt Lights")
    sheen.name = "Pelt Lights"
    t.link(to_world_t.outputs[0], sheen.inputs["Tangent"])
    t.link(to_world_n.outputs[0], sheen.inputs["Normal"])
    shade = t.node("ShaderNodeGroup", node_tree=shading_group(), label="Pelt Fur Shading")
    shade.name = "Pelt Fur Shading"
    t.link(height, shade.inputs["Height"])
    t.link(density, shade.inputs["Density"])
    t.link(to_world_n.outputs[0], shade.inputs["Base Normal"])
    t.link(sheen.outputs["Sheen"], shade.inputs["Sheen"])
    apply_settings_to_node(shade, settings)
    out = t.node("ShaderNodeOutputMaterial")
    t.link(shade.outputs["Shader"], out.inputs["Surface"])
    uv = attr(A.UV).outputs["Vector"]
    return shade, uv, height


def shell_material(name, image, group_index, slices, color_image, lights, settings):
    """Shells whose slice lies in ``image`` (four slices, one per channel): picks the channel of
    slice ceil(h * slices) - 1, so each slice keeps its own mip chain."""
    mat = _material(name)
    t = Tree(mat.node_tree)
    shade, uv, height = _common(t, lights, settings)
    tex = t.node("ShaderNodeTexImage", image=image, interpolation="Linear", extension="REPEAT")
    t.link(uv, tex.inputs["Vector"])
    rgb = t.node("ShaderNodeSeparateColor")
    t.link(tex.outputs["Color"], rgb.inputs[0])
    slice_index = t.math("MINIMUM", t.math("MAXIMUM", t.math("SUBTRACT", t.math("CEIL", t.math("MULTIPLY", height, float(slices))), 1.0), 0.0), float(slices - 1))
    channel = t.math("SUBTRACT", slice_index, float(group_index * A.SLICES_PER_IMAGE))
    coverage = None
    for c, socket in enumerate((rgb.outputs[0], rgb.outputs[1], rgb.outputs[2], tex.outputs["Alpha"])):
        pick = t.math("SUBTRACT", 1.0, t.math("MINIMUM", t.math("ABSOLUTE", t.math("SUBTRACT", channel, float(c))), 1.0))
        part = t.math("MULTIPLY", pick, socket)
        coverage = part if coverage is None else t.math("ADD", coverage, part)
    # Fewer shells than slices (Auto mode far away): each shell stands for slices / shells slices, so
    # its opacity compounds as 1 - (1 - a)^(slices / shells) and the coat keeps its density.
    drawn = t.math("MAXIMUM", t.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=A.SHELL_COUNT).outputs["Fac"], 1.0)
    clear = t.math("POWER", t.math("SUBTRACT", 1.0, coverage, clamp=True), t.math("DIVIDE", float(slices), drawn))
    t.link(t.math("SUBTRACT", 1.0, clear, clamp=True), shade.inputs["Coverage"])
    col = t.node("ShaderNodeTexImage", image=color_image, interpolation="Linear", extension="REPEAT")
    t.link(uv, col.inputs["Vector"])
    t.link(_red(t, col), shade.inputs["Brightness"])
    shade.inputs["Is Fin"].default_value = 0.0
    return mat


def _red(t, tex_node):
    sep = t.node("ShaderNodeSeparateColor")
    t.link(tex_node.outputs["Color"], sep.inputs[0])
    return sep.outputs[0]


def fin_material(name, fin_image, color_brightness, lights, settings):
    mat = _material(name)
    t = Tree(mat.node_tree)
    shade, uv, _height = _common(t, lights, settings)
    tex = t.node("ShaderNodeTexImage", image=fin_image, interpolation="Linear", extension="REPEAT")
    t.link(uv, tex.inputs["Vector"])
    t.link(tex.outputs["Alpha"], shade.inputs["Coverage"])
    shade.inputs["Brightness"].default_value = color_brightness
    shade.inputs["Is Fin"].default_value = 1.0
    return mat


def apply_settings_to_node(node, settings: dict):
    for socket_name, key, _default in SETTINGS:
        if key in settings:
            value = settings[key]
            if socket_name.endswith("Color") and len(value) == 3:
                value = (*value, 1.0)
            node.inputs[socket_name].default_value = value


def apply_settings(material, settings: dict) -> bool:
    """Update a fur material's parameters in place (no rebake). Returns False if it is not Pelt's."""
    node = material.node_tree.nodes.get("Pelt Fur Shading") if material.node_tree else None
    if node is None:
        return False
    apply_settings_to_node(node, settings)
    return True
