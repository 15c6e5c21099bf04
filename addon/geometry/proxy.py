"""The shared group of shadow proxies: one shell of the skin at PROXY_HEIGHT of the fur, turned inside
out, wearing the shadow material (see :func:`shaders.materials.shadow_material`)."""

from __future__ import annotations

import bpy

from ... import attributes as A
from ...shaders.nodetree import tagged_group
from .core import around_core
from .nodes import named

PROXY_NAME = "Pelt Shadow Proxy"
PROXY_TAG = "pelt_proxy_version"
PROXY_VERSION = 1
PROXY_HEIGHT = 0.5   # of the fur height: the caster stands where the coat is about half way through
PROXY_INPUTS = [("Material", "INPUT", "NodeSocketMaterial", {"description": "The proxy's shadow material (set by Pelt)"})]


def find_proxy_group():
    return tagged_group(PROXY_TAG)


def proxy_group():
    """The shared group of shadow proxies: one shell of the skin at PROXY_HEIGHT, turned inside out. Its
    material culls back faces in shadow maps, so only the side away from each light casts: the coat
    shades other objects (and the skin's far side) while its lit side is not shadowed by its own proxy."""
    tree = find_proxy_group()
    if tree is not None and tree[PROXY_TAG] == PROXY_VERSION:
        return tree
    tree = tree or bpy.data.node_groups.new(PROXY_NAME, "GeometryNodeTree")
    t, gi, go, core = around_core(tree, PROXY_INPUTS)
    lift = t.node("GeometryNodeSetPosition")
    t.link(core.outputs["Skin"], lift.inputs["Geometry"])
    t.link(t.vmath("SCALE", named(t, A.LIFT, "FLOAT_VECTOR").outputs["Attribute"], scale=PROXY_HEIGHT), lift.inputs["Offset"])
    flip = t.node("GeometryNodeFlipFaces")
    t.link(lift.outputs[0], flip.inputs["Mesh"])
    mat = t.node("GeometryNodeSetMaterial")
    t.link(flip.outputs[0], mat.inputs["Geometry"])
    t.link(gi.outputs["Material"], mat.inputs["Material"])
    t.link(mat.outputs[0], go.inputs["Geometry"])
    tree[PROXY_TAG] = PROXY_VERSION
    return tree
