"""Small builders for Geometry Nodes trees: named attributes in and out, switches, deletes, samples,
domain changes and lookup tables, on top of :class:`shaders.nodetree.Tree`."""

from __future__ import annotations


def named(t, name_socket, data_type="FLOAT"):
    n = t.node("GeometryNodeInputNamedAttribute", data_type=data_type)
    t.set(n.inputs["Name"], name_socket)
    return n


def store(t, geo, name, value, data_type, domain, selection=None):
    n = t.node("GeometryNodeStoreNamedAttribute", data_type=data_type, domain=domain)
    t.link(geo, n.inputs["Geometry"])
    n.inputs["Name"].default_value = name
    t.set(n.inputs["Value"], value)
    if selection is not None:
        t.set(n.inputs["Selection"], selection)
    return n.outputs[0]


def switch(t, kind, cond, false, true):
    n = t.node("GeometryNodeSwitch", input_type=kind)
    t.set(n.inputs["Switch"], cond)
    t.set(n.inputs["False"], false)
    t.set(n.inputs["True"], true)
    return n.outputs[0]


def delete(t, geo, selection, domain, mode="ALL"):
    n = t.node("GeometryNodeDeleteGeometry", domain=domain, mode=mode)
    t.link(geo, n.inputs["Geometry"])
    t.set(n.inputs["Selection"], selection)
    return n.outputs[0]


def remove(t, geo, names):
    for name in names:
        rm = t.node("GeometryNodeRemoveAttribute")
        t.link(geo, rm.inputs["Geometry"])
        t.set(rm.inputs["Name"], name)
        geo = rm.outputs[0]
    return geo


def sample(t, geo, value, index, data_type, domain="POINT"):
    n = t.node("GeometryNodeSampleIndex", data_type=data_type, domain=domain)
    t.link(geo, n.inputs["Geometry"])
    t.set(n.inputs["Value"], value)
    t.set(n.inputs["Index"], index)
    return n.outputs[0]


def on_domain(t, value, domain, data_type="FLOAT"):
    n = t.node("GeometryNodeFieldOnDomain", data_type=data_type, domain=domain)
    t.link(value, n.inputs[0])
    return n.outputs[0]


def xy(t, vector):
    sep = t.node("ShaderNodeSeparateXYZ")
    t.link(vector, sep.inputs[0])
    return sep.outputs["X"], sep.outputs["Y"]


def table(t, values, index, data_type):
    """values[index] for a field index: an Index Switch holding the list."""
    n = t.node("GeometryNodeIndexSwitch", data_type=data_type)
    while len(n.index_switch_items) < len(values):
        n.index_switch_items.new()
    for i, v in enumerate(values):
        n.inputs[i + 1].default_value = int(v) if data_type == "INT" else float(v)
    t.set(n.inputs["Index"], index)
    return n.outputs[0]
