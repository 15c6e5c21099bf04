"""EEVEE-first node materials for shells and fins, and the lights group that carries the sheen.

The sheen obeys shadows in both engines without a shader of its own: the lights group sums, per
light (every lamp, and the world's dominant lights: see :mod:`.world`), the lookup texture's
highlight weighted by that light's unshadowed irradiance, and the same irradiance alone. Their ratio is a colour; fed to the fur's one diffuse BSDF (on top of the hair's own
colour), the renderer's own lighting multiplies it back by each light's irradiance *with* its shadow.
Where every light is unshadowed that is exactly the sheen; under a shadow it falls with the diffuse
light. One shadow factor serves all lights together (the irradiance-weighted mean).
"""

from __future__ import annotations

import math

import bpy

from .. import compat
from .. import settings as S
from .. import attributes as A
from . import world
from .nodetree import Tree, add_driver, interface, rebuilds, tagged_group

SHADING_NAME = "Pelt Fur Shading"
SHADING_VERSION = 20
SHADING_TAG = "pelt_shading_version"
LIGHTS_TAG = "pelt_lights_key"

_EPS = 1e-6
# The coat against Principled Hair (Chiang) on the same strands in Cycles, on issue 24's sphere, the
# bear coat (benchmarks/tradeoff.py --shading; docs/how-it-works.md, *Light like hair*):
# - AMBIENT_GAIN: how much more strongly the colour takes the world's ambient light than a lamp's. A
#   hair volume takes light from all round deeper and more often than a lamp's from one side, which it
#   shadows: measured ad hoc (stop 39), under a uniform world Principled Hair's fur gave 3.0x what it
#   gave under issue 24's sun at every colour from 0.03 to 0.8, the coat's diffuse lobe 1.4-1.6x (the
#   skin between the strands takes no gain, so the coat needs more than their ratio).
# - TT_STRENGTH, TT_FORWARD: the light a strand passes on forwards (see _transmission). With none, a
#   sun behind the sphere gave the coat 0.06 of the reference's light; a lobe about the light's
#   direction kept suns in front, to the side, behind and above-behind within 10 % of each other.
# Both are set so that the coat sits within 20 % of the reference at 64 px (the tests: sun 0.97,
# behind 1.00, the city HDRI 0.98) and at 128 px with the bear's defaults (the benchmark: 0.86, 0.91,
# 0.80): the coat comes out darker against the reference at the higher resolution.
AMBIENT_GAIN = 3.8
TT_STRENGTH = 13.0
TT_FORWARD = 4.0
TT_TERMINATOR = 0.15


def find_shading():
    return tagged_group(SHADING_TAG, "ShaderNodeTree")


def shading_group():
    """Shared by every fur material: coverage, fades, colour, one diffuse BSDF with the sheen, transparency."""
    tree = find_shading()
    if tree is not None and tree[SHADING_TAG] == SHADING_VERSION:
        return tree
    tree = tree or bpy.data.node_groups.new(SHADING_NAME, "ShaderNodeTree")
    interface(tree, [
        ("Shader", "OUTPUT", "NodeSocketShader", {}),
        ("Cycles Shader", "OUTPUT", "NodeSocketShader", {}),
        ("Coverage", "INPUT", "NodeSocketFloat", {"default_value": 1.0}),
        ("Height", "INPUT", "NodeSocketFloat", {"default_value": 0.0}),
        ("Brightness", "INPUT", "NodeSocketFloat", {"default_value": 1.0}),
        ("Base Normal", "INPUT", "NodeSocketVector", {}),
        ("Density", "INPUT", "NodeSocketFloat", {"default_value": 1.0}),
        ("Sheen", "INPUT", "NodeSocketColor", {"default_value": (0, 0, 0, 1)}),
        ("Irradiance", "INPUT", "NodeSocketColor", {"default_value": (0, 0, 0, 1)}),
        ("Ambient", "INPUT", "NodeSocketColor", {"default_value": (0, 0, 0, 1)}),
        ("Transmission", "INPUT", "NodeSocketColor", {"default_value": (0, 0, 0, 1)}),
        ("Is Fin", "INPUT", "NodeSocketFloat", {"default_value": 0.0}),
        ("Surface RGB", "INPUT", "NodeSocketColor", {"default_value": (0, 0, 0, 1)}),   # pelt_color, where Colour Source gives one
        *S.interface_inputs(S.LOOK),   # the look: Root Color … Sheen Shadowing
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
    # the root colour: the coat's own plus the surface's under this point (pelt_color, Colour Source;
    # 0 where the coat has none, and the coat's own colours then read black), whose tip is it times
    # Tip Tint, so a pattern runs root to tip. Added, not switched: no flag among the object
    # attributes, of which 4.5's EEVEE reads only so many
    surface = I["Surface RGB"]
    lerp = t.node("ShaderNodeMix", data_type="RGBA", blend_type="MIX")
    t.set(lerp.inputs["Factor"], I["Height"])
    t.set(lerp.inputs[6], t.vmath("ADD", I["Root Color"], surface))
    t.set(lerp.inputs[7], t.vmath("ADD", I["Tip Color"], t.vmath("MULTIPLY", surface, I["Tip Tint"])))
    dim = t.math("MULTIPLY", I["Brightness"], shade.outputs["Result"])
    # Hair scatters the world's ambient light AMBIENT_GAIN times as strongly as a lamp's: the colour
    # times (lamps' + gain x ambient irradiance) / (their sum), which the renderer's own lighting
    # (shadows, occlusion) relights: exact where nothing is shadowed, one shadow factor for all light
    lit = t.vmath("ADD", I["Irradiance"], I["Ambient"])
    lit_floor = t.vmath("MAXIMUM", lit, (_EPS, _EPS, _EPS))
    gained = t.vmath("ADD", t.vmath("ADD", I["Irradiance"], t.vmath("SCALE", I["Ambient"], scale=AMBIENT_GAIN)), (_EPS, _EPS, _EPS))
    gain = t.vmath("DIVIDE", gained, t.vmath("ADD", lit, (_EPS, _EPS, _EPS)))
    albedo = t.vmath("MULTIPLY", t.vmath("SCALE", lerp.outputs[2], scale=dim), gain)
    sheen_scale = t.math("MULTIPLY", I["Sheen Strength"], shade.outputs["Result"])
    # the sheen as a diffuse colour: sheen / unshadowed irradiance (the world's ambient included, which
    # relights it too), relit (and shadowed) by the renderer
    ratio = t.vmath("DIVIDE", I["Sheen"], lit_floor)
    shadowed = t.vmath("SCALE", ratio, scale=t.math("MULTIPLY", sheen_scale, I["Sheen Shadowing"]))
    # Shells and fins alike: the colour on one diffuse lobe about the skin's normal, so both take the
    # renderer's cast shadows and world light (a fin used to emit the lamps' unshadowed light instead)
    # light through the strands, in their colour, relit as the sheen is
    through = t.vmath("MULTIPLY", t.vmath("SCALE", lerp.outputs[2], scale=t.math("MULTIPLY", I["Brightness"], TT_STRENGTH)),
                      t.vmath("DIVIDE", I["Transmission"], lit_floor))
    colour = t.vmath("ADD", t.vmath("ADD", albedo, shadowed), through)
    skin_normal = t.vmath("NORMALIZE", I["Base Normal"])
    diffuse = t.node("ShaderNodeBsdfDiffuse")
    t.link(colour, diffuse.inputs["Color"])
    # shade with the skin's normal: a fin card lit by its own normal would flash as it turns to the light
    t.link(skin_normal, diffuse.inputs["Normal"])
    # with Sheen Shadowing off, the old unshadowed sheen as emission (1 / pi as in a diffuse BSDF)
    unshadowed = t.vmath("SCALE", I["Sheen"], scale=t.math("MULTIPLY", sheen_scale,
                                                          t.math("MULTIPLY", t.math("SUBTRACT", 1.0, I["Sheen Shadowing"]), 1.0 / math.pi)))
    # seen by the camera only (directly or through other shells): in a path tracer emission would light
    # the fur around it, which a highlight must not. Not "Is Camera Ray": Cycles clears it behind the
    # first transparent shell; a ray depth of 0 (transparency does not count) is what the camera sees.
    camera_only = t.math("LESS_THAN", t.node("ShaderNodeLightPath").outputs["Ray Depth"], 0.5)
    emit = t.node("ShaderNodeEmission")
    t.link(t.vmath("SCALE", unshadowed, scale=camera_only), emit.inputs["Color"])
    add = t.node("ShaderNodeAddShader")
    t.link(diffuse.outputs[0], add.inputs[0])
    t.link(emit.outputs[0], add.inputs[1])
    out = t.node("NodeGroupOutput")
    transparent = t.node("ShaderNodeBsdfTransparent").outputs[0]
    mix = t.node("ShaderNodeMixShader")
    t.link(alpha, mix.inputs["Fac"])
    t.link(transparent, mix.inputs[1])
    t.link(add.outputs[0], mix.inputs[2])
    t.link(mix.outputs[0], out.inputs["Shader"])
    # Cycles' Diffuse BSDF takes light only from the viewer's side of the *geometric* surface, so a shell
    # seen from behind (at the silhouette) went dark there (the fringe measured 1.7x brighter in EEVEE,
    # whose diffuse answers max(0, N.L) on either side). Where Cycles sees a shell's back, a Translucent
    # BSDF about -N gives the same max(0, N.L), shadows included, and gathers its indirect light from
    # the outside as the diffuse lobe does from the front.
    # A fin card stands across the skin: light on either side of it lights the hair, so a fin takes both
    # lobes (its skin normal lies in the card's plane, where Cycles would bend it towards the card's
    # own normal unless the fin material turns Bump Map Correction off). Measured on one card, Cycles'
    # translucent lobe lights from both sides by its own normal, so the viewer's side is lit twice: an
    # open gap (the relit sheen on fins is brighter than the computed one; see test_sheen_obeys_shadows).
    # The translucent lobe alone is right on a card but broke EEVEE/Cycles agreement on the fringe.
    backfacing = geom.outputs["Backfacing"]
    front = t.node("ShaderNodeBsdfDiffuse")
    t.link(t.vmath("SCALE", colour, scale=t.math("MAXIMUM", t.math("SUBTRACT", 1.0, backfacing), I["Is Fin"])), front.inputs["Color"])
    t.link(skin_normal, front.inputs["Normal"])
    back = t.node("ShaderNodeBsdfTranslucent")
    t.link(t.vmath("SCALE", colour, scale=t.math("MAXIMUM", backfacing, I["Is Fin"])), back.inputs["Color"])
    t.link(t.vmath("SCALE", skin_normal, scale=-1.0), back.inputs["Normal"])
    lobe = t.node("ShaderNodeAddShader")
    t.link(front.outputs[0], lobe.inputs[0])
    t.link(back.outputs[0], lobe.inputs[1])
    cycles_add = t.node("ShaderNodeAddShader")
    t.link(lobe.outputs[0], cycles_add.inputs[0])
    t.link(emit.outputs[0], cycles_add.inputs[1])
    # Bounce rays pass through the fur in Cycles: light scattered from shell to shell (which EEVEE's
    # shells cannot have) made the bear's fur 17 % brighter there. The fur still receives the bounce
    # light of everything else.
    path = t.node("ShaderNodeLightPath")
    bounce = t.math("MAXIMUM", path.outputs["Is Diffuse Ray"], path.outputs["Is Transmission Ray"])
    cycles = t.node("ShaderNodeMixShader")
    t.link(t.math("MULTIPLY", alpha, t.math("SUBTRACT", 1.0, bounce)), cycles.inputs["Fac"])
    t.link(transparent, cycles.inputs[1])
    t.link(cycles_add.outputs[0], cycles.inputs[2])
    t.link(cycles.outputs[0], out.inputs["Cycles Shader"])
    tree[SHADING_TAG] = SHADING_VERSION
    return tree


def scene_lights(scene):
    """Lights the fur reacts to: every light object in the scene, in a stable order."""
    return sorted((o for o in scene.objects if o.type == "LIGHT"), key=lambda o: o.name)


LIGHTS_VERSION = 2   # raised when the lights group's outputs change, so a saved coat's group is rebuilt


def lights_key(scene, lut_image=None) -> str:
    key = f"v{LIGHTS_VERSION}:" + "|".join(f"{o.name}:{o.data.type}" for o in scene_lights(scene))
    key += "~" + world.key(scene)
    if lut_image is not None:
        key += f"#{lut_image.name}:{lut_image.size[0]}"
    return key


def _lut_bilinear(t, lut_image, u, v):
    """The lookup texture at (u, v) in [-1, 1], filtered by hand: four unfiltered (Closest) taps blended
    bilinearly. A filtered image node lets the GPU pick its footprint from screen-space derivatives of
    (u, v), which are not smooth across a stack of dithered shells: EEVEE then drew a 2- and 4-pixel
    grid over the fur (with anisotropic filtering on; none with Closest taps or filtering off)."""
    size = float(lut_image.size[0])

    def texel(c):   # texel-centre coordinate, its floor and fraction
        x = t.math("SUBTRACT", t.math("MULTIPLY", t.math("MULTIPLY_ADD", c, 0.5, 0.5), size), 0.5)
        x0 = t.math("FLOOR", x)
        return x0, t.math("SUBTRACT", x, x0)

    x0, fx = texel(u)
    y0, fy = texel(v)
    taps = {}
    for dx in (0, 1):
        for dy in (0, 1):
            uv = t.node("ShaderNodeCombineXYZ")
            t.link(t.math("DIVIDE", t.math("ADD", x0, dx + 0.5), size), uv.inputs["X"])
            t.link(t.math("DIVIDE", t.math("ADD", y0, dy + 0.5), size), uv.inputs["Y"])
            tex = t.node("ShaderNodeTexImage", image=lut_image, interpolation="Closest", extension="EXTEND")
            t.link(uv.outputs[0], tex.inputs["Vector"])
            taps[dx, dy] = tex.outputs["Color"]

    def mix(fac, a, b):
        n = t.node("ShaderNodeMix", data_type="RGBA", blend_type="MIX")
        t.set(n.inputs["Factor"], fac)
        t.set(n.inputs[6], a)
        t.set(n.inputs[7], b)
        return n.outputs[2]

    return mix(fy, mix(fx, taps[0, 0], taps[1, 0]), mix(fx, taps[0, 1], taps[1, 1]))


@rebuilds
def lights_group(name: str, lut_image, scene, existing=None):
    """Per light, the lookup texture's sheen times its unshadowed irradiance (output Sheen) and that
    irradiance (output Irradiance). Each light's direction, colour and strength come through drivers
    that are simple expressions, so they run with auto-run scripts off."""
    tree = existing or bpy.data.node_groups.new(name, "ShaderNodeTree")
    if tree.animation_data:
        tree.animation_data_clear()
    interface(tree, [
        ("Sheen", "OUTPUT", "NodeSocketColor", {}),
        ("Irradiance", "OUTPUT", "NodeSocketColor", {}),
        ("Ambient", "OUTPUT", "NodeSocketColor", {}),
        ("Transmission", "OUTPUT", "NodeSocketColor", {}),
        ("Tangent", "INPUT", "NodeSocketVector", {}),
        ("Normal", "INPUT", "NodeSocketVector", {}),
    ])
    t = Tree(tree)
    gi = t.node("NodeGroupInput")
    geom = t.node("ShaderNodeNewGeometry")
    tangent = t.vmath("NORMALIZE", gi.outputs["Tangent"])
    normal = t.vmath("NORMALIZE", gi.outputs["Normal"])
    v = t.vmath("DOT_PRODUCT", tangent, geom.outputs["Incoming"], out="Value")
    tree.animation_data_create()
    sources = []   # per light: (direction towards it, colour, strength)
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
            sources.append((t.vmath("NORMALIZE", where.outputs[0]), col.outputs[0], power.outputs[0]))
        else:
            offset = t.vmath("SUBTRACT", where.outputs[0], geom.outputs["Position"])
            d2 = t.math("MAXIMUM", t.vmath("DOT_PRODUCT", offset, offset, out="Value"), 1e-6)
            # Blender's point lights: radiant intensity P / (4 pi), and its extra 1 / pi
            sources.append((t.vmath("NORMALIZE", offset), col.outputs[0],
                            t.math("DIVIDE", power.outputs[0], t.math("MULTIPLY", d2, 4 * math.pi * math.pi))))
    # The world's dominant lights (an HDRI's sun, say) as distant lights of constant direction and
    # irradiance, found when the world changes (see shaders.world); the renderer's own world light
    # then relights and shadows their sheen as it relights a lamp's.
    world_lights, ambient = world.light(scene)
    for direction, irradiance in world_lights:
        where = t.node("ShaderNodeCombineXYZ", label="World light direction")
        col = t.node("ShaderNodeCombineXYZ", label="World light irradiance")
        for i in range(3):
            where.inputs[i].default_value = float(direction[i])
            col.inputs[i].default_value = float(irradiance[i])
        sources.append((where.outputs[0], col.outputs[0], 1.0))
    sheen_total = irradiance_total = through_total = None
    for to_light, colour, strength in sources:
        u = t.vmath("DOT_PRODUCT", tangent, to_light, out="Value")
        cosine = t.math("MAXIMUM", t.vmath("DOT_PRODUCT", normal, to_light, out="Value"), 0.0)   # N.L, shared by both
        term, irradiance = _light_terms(t, lut_image, u, v, cosine, colour, strength)
        through = _transmission(t, tangent, u, to_light, geom.outputs["Incoming"], cosine, colour, strength)
        sheen_total = term if sheen_total is None else t.vmath("ADD", sheen_total, term)
        irradiance_total = irradiance if irradiance_total is None else t.vmath("ADD", irradiance_total, irradiance)
        through_total = through if through_total is None else t.vmath("ADD", through_total, through)
    out = t.node("NodeGroupOutput")
    if sheen_total is not None:
        t.link(sheen_total, out.inputs["Sheen"])
        t.link(irradiance_total, out.inputs["Irradiance"])
        t.link(through_total, out.inputs["Transmission"])
    if ambient is not None and float(abs(ambient).max()) > 0.0:
        t.link(_ambient_irradiance(t, ambient, normal), out.inputs["Ambient"])
    tree[LIGHTS_TAG] = lights_key(scene, lut_image)
    return tree


def _ambient_irradiance(t, coefficients, normal):
    """The world's ambient irradiance on the skin (RGB, clamped at 0): the nine polynomials of
    furgen.environment.sh_polynomials at the normal, weighted by their RGB coefficients."""
    xyz = t.node("ShaderNodeSeparateXYZ")
    t.link(normal, xyz.inputs[0])
    x, y, z = xyz.outputs
    polynomials = [None, x, y, z, t.math("MULTIPLY", x, y), t.math("MULTIPLY", y, z), t.math("MULTIPLY", x, z),
                   t.math("MULTIPLY_ADD", t.math("MULTIPLY", z, z), 3.0, -1.0),
                   t.math("SUBTRACT", t.math("MULTIPLY", x, x), t.math("MULTIPLY", y, y))]
    total = t.node("ShaderNodeCombineXYZ", label="Ambient constant")
    for i in range(3):
        total.inputs[i].default_value = float(coefficients[0][i])
    total = total.outputs[0]
    for polynomial, rgb in zip(polynomials[1:], coefficients[1:]):
        if float(abs(rgb).max()) == 0.0:
            continue
        term = t.node("ShaderNodeCombineXYZ", label="Ambient term")
        for i in range(3):
            term.inputs[i].default_value = float(rgb[i])
        total = t.vmath("ADD", total, t.vmath("SCALE", term.outputs[0], scale=polynomial))
    return t.vmath("MAXIMUM", total, (0.0, 0.0, 0.0))


def _transmission(t, tangent, u, to_light, view, cosine, colour, strength):
    """One light's forward scattering through the fur: what a strand catches of it (its irradiance
    across the strand, |L - (T.L) T|), sent on towards the viewer in a lobe about the light's own
    direction (a von Mises-Fisher lobe of concentration TT_FORWARD, 1 straight through, L.V = -1).
    It stands in for Marschner's TT lobe and the forward-scattered light of a hair volume, which a
    backlit coat's diffuse lobe about the skin lacks (see TT_STRENGTH). It does not fall with N.L:
    Principled Hair lit from behind is as bright at the terminator as square on; it fades out over the
    last TT_TERMINATOR of N.L (``cosine``, clamped at 0), where the renderer's own N.L, which
    relights it, reaches 0."""
    across = t.vmath("SUBTRACT", to_light, t.vmath("SCALE", tangent, scale=u))
    caught = t.math("MULTIPLY", t.vmath("LENGTH", across, out="Value"), strength)
    forward = t.math("EXPONENT", t.math("MULTIPLY", t.math("ADD", t.vmath("DOT_PRODUCT", to_light, view, out="Value"), 1.0), -TT_FORWARD))
    fade = t.math("DIVIDE", cosine, TT_TERMINATOR, clamp=True)
    return t.vmath("SCALE", colour, scale=t.math("MULTIPLY", t.math("MULTIPLY", caught, forward), fade))


def _light_terms(t, lut_image, u, v, cosine, colour, strength):
    """One light's sheen (the lookup texture's lobe times its unshadowed irradiance on the skin, whose
    N.L clamped at 0 is ``cosine``) and that irradiance, per colour channel."""
    rgb = t.node("ShaderNodeSeparateColor")
    t.link(_lut_bilinear(t, lut_image, u, v), rgb.inputs[0])
    lobe = t.math("MULTIPLY_ADD", rgb.outputs[2], 0.5, rgb.outputs[1])   # primary + half the secondary
    irradiance = t.vmath("SCALE", colour, scale=t.math("MULTIPLY", cosine, strength))
    return t.vmath("SCALE", irradiance, scale=lobe), irradiance


def _material(name, existing=None):
    mat = existing or bpy.data.materials.new(name)
    mat.use_nodes = True
    compat.set_dithered(mat)
    mat.use_backface_culling = False
    return mat


def _common(t: Tree, lights, tangent=None, fixed=None):
    """Attribute nodes, the lights group and the shading group every fur material shares. ``tangent``:
    a world-space hair direction socket (default: the coat's pelt_tangent attribute); ``fixed``: look
    inputs held at a constant instead of read from the object ({socket name: value})."""
    fixed = fixed or {}
    def attr(name):
        return t.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=name)

    height = attr(A.HEIGHT).outputs["Fac"]
    density = t.math("SUBTRACT", 1.0, attr(A.BARE).outputs["Fac"])   # pelt_bare is stored only with a mask
    to_world_n = t.node("ShaderNodeVectorTransform", vector_type="NORMAL", convert_from="OBJECT", convert_to="WORLD")
    t.link(attr(A.BASE_NORMAL).outputs["Vector"], to_world_n.inputs[0])
    to_world_t = t.node("ShaderNodeVectorTransform", vector_type="VECTOR", convert_from="OBJECT", convert_to="WORLD")
    t.link(attr(A.TANGENT).outputs["Vector"], to_world_t.inputs[0])
    sheen = t.node("ShaderNodeGroup", node_tree=lights, label="Pelt Lights")
    sheen.name = "Pelt Lights"
    t.link(to_world_t.outputs[0] if tangent is None else tangent, sheen.inputs["Tangent"])
    t.link(to_world_n.outputs[0], sheen.inputs["Normal"])
    shade = t.node("ShaderNodeGroup", node_tree=shading_group(), label="Pelt Fur Shading")
    shade.name = "Pelt Fur Shading"
    t.link(height, shade.inputs["Height"])
    t.link(density, shade.inputs["Density"])
    t.link(attr(A.COLOR).outputs["Color"], shade.inputs["Surface RGB"])
    t.link(to_world_n.outputs[0], shade.inputs["Base Normal"])
    t.link(sheen.outputs["Sheen"], shade.inputs["Sheen"])
    t.link(sheen.outputs["Irradiance"], shade.inputs["Irradiance"])
    t.link(sheen.outputs["Ambient"], shade.inputs["Ambient"])
    t.link(sheen.outputs["Transmission"], shade.inputs["Transmission"])
    # The look comes from the coat object's own custom properties (object attributes): a change is a
    # uniform to EEVEE, no shader rebuild; coats differing only in look share one material; and a file
    # renders without Pelt, which is not needed to read them.
    for socket_name, value in fixed.items():
        shade.inputs[socket_name].default_value = value
    for socket_name, row in S.inputs_of(S.LOOK):
        key = row.key
        if socket_name in fixed:
            continue
        look = t.node("ShaderNodeAttribute", attribute_type="OBJECT", attribute_name=look_attribute(key))
        # (by the row's kind, not its name: Tip Tint is a colour too)
        t.link(look.outputs["Color"] if row.kind == "color" else look.outputs["Fac"], shade.inputs[socket_name])
    for target, socket in (("EEVEE", "Shader"), ("CYCLES", "Cycles Shader")):
        out = t.node("ShaderNodeOutputMaterial", target=target)
        t.link(shade.outputs[socket], out.inputs["Surface"])
    uv = attr(A.UV).outputs["Vector"]
    return shade, uv, height


def _variant_weights(t, levels):
    """Each Surface Map variant's weight at the shading point: the maps' values (pelt_variant, x and y)
    placed among their baked ``levels`` (one list per map) and blended bilinearly (tent weights that sum
    to 1; furgen.variants.blend_weights computes the same)."""
    values = t.node("ShaderNodeSeparateXYZ")
    t.link(t.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=A.VARIANT).outputs["Vector"], values.inputs[0])
    per_axis = []
    for axis, lv in enumerate(levels):
        if len(lv) == 1:   # a map of one value (beside one that varies): every point takes its one level
            per_axis.append([1.0])
            continue
        index = None
        for low, high in zip(lv[:-1], lv[1:]):   # one clamped ramp per gap between levels
            ramp = t.node("ShaderNodeMapRange", clamp=True)
            t.link(values.outputs[axis], ramp.inputs["Value"])
            ramp.inputs["From Min"].default_value, ramp.inputs["From Max"].default_value = float(low), float(high)
            index = ramp.outputs["Result"] if index is None else t.math("ADD", index, ramp.outputs["Result"])
        hats = [t.math("MAXIMUM", t.math("SUBTRACT", 1.0, t.math("ABSOLUTE", t.math("SUBTRACT", index, float(i)))), 0.0)
                for i in range(len(lv))]
        per_axis.append(hats)
    if len(per_axis) == 1:
        return per_axis[0]
    return [t.math("MULTIPLY", a, b) for a in per_axis[0] for b in per_axis[1]]


def _blend(t, weights, values):
    """Sum of ``values`` weighted by ``weights`` (the one value itself when there is no other)."""
    if len(values) == 1:
        return values[0]
    out = None
    for w, v in zip(weights, values):
        part = t.math("MULTIPLY", w, v)
        out = part if out is None else t.math("ADD", out, part)
    return out


@rebuilds
def shell_material(name, image, group_index, slices, color_image, lights, existing=None, variants=(), levels=()):
    """Shells whose slice lies in ``image`` (four slices, one per channel). A shell at relative height h
    shows slice round(h * slices) - 1 (shells sit at slice heights), and stands for ``pelt_weight``
    slices (0 for a faded-out shell). ``variants``: the Surface Map variants' (shell image, colour
    image) past the first, blended by ``levels`` (see :func:`_variant_weights`)."""
    mat = _material(name, existing)
    t = Tree(mat.node_tree)
    shade, uv, height = _common(t, lights)
    slice_index = t.math("SUBTRACT", t.math("ROUND", t.math("MULTIPLY", height, float(slices))), 1.0)
    channel = t.math("SUBTRACT", slice_index, float(group_index * A.SLICES_PER_IMAGE))
    picks = [t.math("SUBTRACT", 1.0, t.math("MINIMUM", t.math("ABSOLUTE", t.math("SUBTRACT", channel, float(c))), 1.0)) for c in range(4)]
    coverages, unions, brightness = [], [], []
    for shells_image, colour_image in ((image, color_image), *variants):
        tex = t.node("ShaderNodeTexImage", image=shells_image, interpolation="Linear", extension="REPEAT")
        t.link(uv, tex.inputs["Vector"])
        rgb = t.node("ShaderNodeSeparateColor")
        t.link(tex.outputs["Color"], rgb.inputs[0])
        coverage = None
        for pick, socket in zip(picks, (rgb.outputs[0], rgb.outputs[1], rgb.outputs[2], tex.outputs["Alpha"])):
            part = t.math("MULTIPLY", pick, socket)
            coverage = part if coverage is None else t.math("ADD", coverage, part)
        col = t.node("ShaderNodeTexImage", image=colour_image, interpolation="Linear", extension="REPEAT")
        t.link(uv, col.inputs["Vector"])
        coverages.append(coverage)
        unions.append(col.outputs["Alpha"])
        brightness.append(_red(t, col))
    weights = _variant_weights(t, levels) if variants else [1.0]
    coverage = _blend(t, weights, coverages)
    t.link(_blend(t, weights, brightness), shade.inputs["Brightness"])
    # A shell standing for w slices (fewer shells than slices) stands in for the others with their
    # share of the coat's whole transmittance T = 1 - union (the colour map's alpha): (1 - a) T^fill,
    # fill being their part of the coat's mean optical depth (furgen.shells). The drawn shells
    # together keep the coat's coverage, placed where the slices hold it. Compounding its own coverage
    # (1 - (1 - a)^w) instead counted the same hairs w times: Cycles, which samples every texel, lost
    # 20-40 % of the bear's coverage at 8 and 4 of 32 shells. A shell coming in ramps up from 0.
    weight = t.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=A.WEIGHT).outputs["Fac"]
    union = _blend(t, weights, unions)
    own = t.math("POWER", t.math("MAXIMUM", t.math("SUBTRACT", 1.0, coverage), 1e-4), t.math("MINIMUM", weight, 1.0))
    share = t.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=A.FILL).outputs["Fac"]
    rest = t.math("POWER", t.math("MAXIMUM", t.math("SUBTRACT", 1.0, union), 1e-4), share)
    # transmittances floored above 0 so that a weight of 0 gives exactly 0 opacity, never 0^0
    t.link(t.math("SUBTRACT", 1.0, t.math("MULTIPLY", own, rest), clamp=True), shade.inputs["Coverage"])
    # ... and it is coloured (root to tip, self-shadow) at the middle of the slices it stands for, not
    # at its own height: the top shells would otherwise paint the lower hairs in tip colours
    group_middle = t.math("SUBTRACT", height, t.math("DIVIDE", t.math("MAXIMUM", t.math("SUBTRACT", weight, 1.0), 0.0), 2.0 * slices))
    t.link(t.math("MAXIMUM", group_middle, 0.0), shade.inputs["Height"])
    shade.inputs["Is Fin"].default_value = 0.0
    return mat


def _red(t, tex_node):
    sep = t.node("ShaderNodeSeparateColor")
    t.link(tex_node.outputs["Color"], sep.inputs[0])
    return sep.outputs[0]


@rebuilds
def fin_material(name, fin_image, color_brightness, lights, existing=None, variants=(), levels=()):
    """Fins: ``fin_image``'s strands seen from the side (``variants``: the Surface Map variants' fin images
    past the first, blended by ``levels`` as the shells blend theirs)."""
    mat = _material(name, existing)
    t = Tree(mat.node_tree)
    shade, uv, _height = _common(t, lights)
    alphas = []
    for image in (fin_image, *variants):
        tex = t.node("ShaderNodeTexImage", image=image, interpolation="Linear", extension="REPEAT")
        t.link(uv, tex.inputs["Vector"])
        alphas.append(tex.outputs["Alpha"])
    alpha = _blend(t, _variant_weights(t, levels) if variants else [1.0], alphas)
    # The texture holds one optical depth of strands; a fin stands for the chord a grazing line of
    # sight crosses there, pelt_fin_weight of the coat's mean (1 where it is missing)
    weight = t.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=A.FIN_WEIGHT).outputs["Fac"]
    weight = t.math("ADD", weight, t.math("LESS_THAN", weight, 1e-6))
    clear = t.math("MAXIMUM", t.math("SUBTRACT", 1.0, alpha), 1e-4)
    t.link(t.math("SUBTRACT", 1.0, t.math("POWER", clear, weight), clamp=True), shade.inputs["Coverage"])
    set_fin_brightness(mat, color_brightness)
    shade.inputs["Is Fin"].default_value = 1.0
    compat.keep_shading_normal(mat)
    return mat


def set_fin_brightness(mat, color_brightness):
    """A fin material's mean strand brightness, set in place (a rebake with another seed changes it)."""
    mat.node_tree.nodes["Pelt Fur Shading"].inputs["Brightness"].default_value = color_brightness


@rebuilds
def curves_material(name, lights, brightness_attribute="pelt_brightness", existing=None):
    """Hair curves shaded as the coat is (the same diffuse, sheen lookup and look settings), each strand
    lit along its own tangent and opaque: the reference the shells approximate measures geometry, not
    a different shading model."""
    mat = _material(name, existing)
    t = Tree(mat.node_tree)
    # a strand never fades by viewing angle as a shell does
    shade, _uv, _height = _common(t, lights, tangent=t.node("ShaderNodeNewGeometry").outputs["Tangent"],
                                  fixed={"Shell Fade Angle": 0.0})
    bright = t.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=brightness_attribute)
    t.link(bright.outputs["Fac"], shade.inputs["Brightness"])
    shade.inputs["Coverage"].default_value = 1.0
    shade.inputs["Is Fin"].default_value = 0.0
    return mat


def shadow_material(name, existing=None):
    """The shadow proxy's material (its object is seen by shadow rays only). EEVEE: opaque, with back
    faces culled in shadow maps, so the inside-out proxy casts from its far side only. Cycles has no
    such culling: its output lets shadow rays through where they leave the proxy (front faces, as the
    proxy is inside out) and stops them where they enter it."""
    mat = existing or bpy.data.materials.new(name)
    mat.use_nodes = True
    mat.use_backface_culling_shadow = True
    mat.use_transparent_shadow = True   # Cycles reads the shader's transparency only with this on
    t = Tree(mat.node_tree)
    eevee = t.node("ShaderNodeOutputMaterial", target="EEVEE")
    t.link(t.node("ShaderNodeBsdfDiffuse").outputs[0], eevee.inputs["Surface"])
    mix = t.node("ShaderNodeMixShader")
    t.link(t.node("ShaderNodeNewGeometry").outputs["Backfacing"], mix.inputs[0])
    t.link(t.node("ShaderNodeBsdfTransparent").outputs[0], mix.inputs[1])
    t.link(t.node("ShaderNodeBsdfDiffuse").outputs[0], mix.inputs[2])
    cycles = t.node("ShaderNodeOutputMaterial", target="CYCLES")
    t.link(mix.outputs[0], cycles.inputs["Surface"])
    return mat


def look_attribute(key: str) -> str:
    """The coat object's custom property that carries one look setting to its materials."""
    return f"pelt_{key}"


def apply_look(obj, settings: dict):
    """Write a coat's look settings where its materials read them (no material changes)."""
    for _socket, row in S.inputs_of(S.LOOK):
        key = row.key
        if key in settings:
            value = settings[key]
            obj[look_attribute(key)] = tuple(float(c) for c in value) if isinstance(value, (tuple, list)) else float(value)
    obj.update_tag()
