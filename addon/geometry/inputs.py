"""The coat modifier's inputs, declared from the settings table (``settings.COAT``), and reading and
writing them on a modifier by name."""

from __future__ import annotations

from contextlib import contextmanager

from ... import settings as S
from ...shaders.nodetree import interface

def declare(tree, group=S.COAT, outputs=(("Geometry", "OUTPUT", "NodeSocketGeometry", {}),), extra=()):
    """(Re)declare ``tree``'s interface: ``outputs``, then the inputs of ``group`` from the settings
    table in its order, then ``extra`` inputs of the tree's own."""
    interface(tree, list(outputs) + S.interface_inputs(group) + list(extra))


def input_names(group=S.COAT):
    return [name for name, _row in S.inputs_of(group)]


def set_input(modifier, name, value):
    """Set a modifier input by its interface name."""
    item = modifier.node_group.interface.items_tree[name]
    modifier[item.identifier] = value


def set_inputs(modifier, values: dict):
    """Set the modifier inputs its group has, by interface name (a group from an older Pelt, in an
    older file, may lack the newest)."""
    have = modifier.node_group.interface.items_tree
    for name, value in values.items():
        if name in have:
            modifier[have[name].identifier] = value


def get_input(modifier, name):
    return modifier[modifier.node_group.interface.items_tree[name].identifier]


def input_path(modifier, name) -> str:
    return f'modifiers["{modifier.name}"]["{modifier.node_group.interface.items_tree[name].identifier}"]'


@contextmanager
def measuring(furs):
    """While inside, each coat of ``furs`` outputs only its measured skin (its Measure input): the
    skin as the node tree sees it, with the wanted shell count and the top shell's lift. An ID-property
    write does not tag the object by itself, hence the update tags."""
    mods = [f.modifiers["Pelt"] for f in furs]
    for f, mod in zip(furs, mods):
        set_input(mod, "Measure", True)
        f.update_tag()
    try:
        yield
    finally:
        for f, mod in zip(furs, mods):
            set_input(mod, "Measure", False)
            f.update_tag()
