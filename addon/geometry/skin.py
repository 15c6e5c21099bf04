"""Simplify Skin's shared group: the surface fetched into the coat object's own modifier stack (in its
space, as the coat's Object Info reads it), so that a Decimate modifier after it can un-subdivide it
before the coat grows from it. Topology alone decides what un-subdividing keeps, so a deforming
surface keeps its coarse skin from frame to frame."""

from __future__ import annotations

import bpy

from ...shaders.nodetree import Tree, interface, tagged_group

SKIN_NAME = "Pelt Skin"
SKIN_TAG = "pelt_skin_version"
SKIN_VERSION = 1
SKIN_MODIFIER = "Pelt Skin"           # the coat object's first modifier: this group
SIMPLIFY_MODIFIER = "Pelt Simplify"   # its second: Decimate, Un-Subdivide


def find_skin_group():
    return tagged_group(SKIN_TAG)


def skin_group():
    """The shared group: Surface in, its evaluated geometry out (relative to the coat object)."""
    tree = find_skin_group()
    if tree is not None and tree[SKIN_TAG] == SKIN_VERSION:
        return tree
    tree = tree or bpy.data.node_groups.new(SKIN_NAME, "GeometryNodeTree")
    interface(tree, [("Geometry", "OUTPUT", "NodeSocketGeometry", {}),
                     ("Surface", "INPUT", "NodeSocketObject", {"description": "The mesh the fur grows on (set by Pelt)"})])
    t = Tree(tree)
    gi = t.node("NodeGroupInput")
    go = t.node("NodeGroupOutput")
    info = t.node("GeometryNodeObjectInfo", transform_space="RELATIVE")
    t.link(gi.outputs["Surface"], info.inputs["Object"])
    t.link(info.outputs["Geometry"], go.inputs["Geometry"])
    tree[SKIN_TAG] = SKIN_VERSION
    return tree
