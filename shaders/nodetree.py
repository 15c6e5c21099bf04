"""A small helper that builds node trees from code: nodes by type, links by socket name or index."""

from __future__ import annotations

import functools
from contextlib import contextmanager

import bpy


def _remove(block):
    (bpy.data.materials if isinstance(block, bpy.types.Material) else bpy.data.node_groups).remove(block)


@contextmanager
def rebuilding(existing):
    """Rebuild ``existing`` (a node group or material, or None) in place, fast: while the block runs its
    users (materials, modifiers, pointers) hold a copy of it instead, then hold it again, so it keeps
    its identity and its users keep their links (the copy has the same interface identifiers).

    Each edit of a tree that materials or modifiers use makes Blender update every user: 6 ms a node
    on the demo's lights group, against 0.2 ms in a tree nothing uses. A build that fails or is
    abandoned half way leaves its users on the copy, which takes ``existing``'s name."""
    if existing is None:
        yield
        return
    stand_in = existing.copy()
    existing.user_remap(stand_in)
    built = False
    try:
        yield
        built = True
    finally:
        if built:
            stand_in.user_remap(existing)
            _remove(stand_in)
        else:
            name = existing.name
            _remove(existing)
            stand_in.name = name


def rebuilds(build):
    """Decorator: ``build(..., existing=block)`` runs inside :func:`rebuilding` of that block."""
    @functools.wraps(build)
    def wrapped(*args, existing=None, **kwargs):
        with rebuilding(existing):
            return build(*args, existing=existing, **kwargs)
    return wrapped


class Tree:
    def __init__(self, tree, clear=True):
        self.tree = tree
        if clear:
            tree.nodes.clear()
        self.nodes = tree.nodes
        self._x = 0

    def node(self, kind: str, inputs: dict | None = None, **props):
        n = self.nodes.new(kind)
        n.location = (self._x, 0)
        self._x += 180
        for k, v in props.items():
            # every property set updates the whole tree (a cost that grows with it): skip the defaults
            if getattr(n, k) != v:
                setattr(n, k, v)
        for k, v in (inputs or {}).items():
            self.set(n.inputs[k], v)
        return n

    def set(self, socket, value):
        """Link ``value`` into ``socket`` if it is a socket, else set its default value."""
        if hasattr(value, "is_output"):
            self.tree.links.new(value, socket)
        else:
            socket.default_value = value
        return socket

    def link(self, out, inp):
        return self.tree.links.new(out, inp)

    # shorthands for the ubiquitous math nodes; arguments are sockets or constants
    def math(self, op, a, b=None, c=None, clamp=False):
        n = self.node("ShaderNodeMath", operation=op, use_clamp=clamp)
        for i, v in enumerate((a, b, c)):
            if v is not None:
                self.set(n.inputs[i], v)
        return n.outputs[0]

    def vmath(self, op, a, b=None, scale=None, out=0):
        n = self.node("ShaderNodeVectorMath", operation=op)
        self.set(n.inputs[0], a)
        if b is not None:
            self.set(n.inputs[1], b)
        if scale is not None:
            self.set(n.inputs["Scale"], scale)
        return n.outputs[out]


def tagged_group(tag: str, kind: str = "GeometryNodeTree"):
    """The file's node group of ``kind`` that carries the ID property ``tag`` (found by its tag, so a
    renamed group is still found), or None."""
    return next((g for g in bpy.data.node_groups if g.bl_idname == kind and tag in g), None)


def interface(tree, sockets):
    """(Re)declare a node group's interface: [(name, in_out, socket_type, props), …].

    An interface that already has these sockets is kept (only their properties are set again): clearing
    it would unlink every group node that uses the tree, in every material and modifier."""
    have = [(i.name, i.in_out, i.socket_type) for i in tree.interface.items_tree if i.item_type == "SOCKET"]
    want = [(name, in_out, kind) for name, in_out, kind, _props in sockets]
    if have != want:
        tree.interface.clear()
        for name, in_out, kind, _props in sockets:
            tree.interface.new_socket(name, in_out=in_out, socket_type=kind)
    made = {}
    items = [i for i in tree.interface.items_tree if i.item_type == "SOCKET"]
    for item, (name, _in_out, _kind, props) in zip(items, sockets):
        for k, v in props.items():
            setattr(item, k, v)
        made[name] = item
    return made


def add_driver(owner, data_path, variables, expression="v"):
    """A scripted driver on ``owner.data_path`` reading single properties: variables are
    (name, id_type, id, data_path). Kept to simple expressions, which run with auto-run scripts off."""
    owner.driver_remove(data_path)
    drv = owner.driver_add(data_path).driver
    drv.type = "SCRIPTED"
    for name, id_type, target, path in variables:
        var = drv.variables.new()
        var.name = name
        var.type = "SINGLE_PROP"
        var.targets[0].id_type = id_type
        var.targets[0].id = target
        var.targets[0].data_path = path
    drv.expression = expression
    return drv
