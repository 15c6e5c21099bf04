"""A binary glTF read back with numpy: its JSON, its accessors, and glTF's axes turned into Blender's."""

import json
import struct
from pathlib import Path

import numpy as np


def read_glb(path):
    """A binary glTF's JSON and its binary chunk."""
    data = Path(path).read_bytes()
    length, kind = struct.unpack("<II", data[12:20])
    assert kind == 0x4E4F534A   # "JSON"
    js = json.loads(data[20:20 + length])
    rest = data[20 + length:]
    blob = b""
    if len(rest) >= 8:
        size, kind = struct.unpack("<II", rest[:8])
        assert kind == 0x004E4942   # "BIN"
        blob = rest[8:8 + size]
    return js, blob


def glb_accessor(js, blob, index):
    """Accessor ``index`` of a glTF as a numpy array (count, components)."""
    acc = js["accessors"][index]
    view = js["bufferViews"][acc["bufferView"]]
    dtype = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    stride = view.get("byteStride", 0) or np.dtype(dtype).itemsize * width
    raw = np.frombuffer(blob, np.uint8, count=stride * (acc["count"] - 1) + np.dtype(dtype).itemsize * width, offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, (acc["count"], np.dtype(dtype).itemsize * width), (stride, 1))
    return np.ascontiguousarray(rows).view(dtype).reshape(acc["count"], width)


def to_gltf_axes(v):
    """Blender's +Z up to glTF's +Y up: one vector, as a list (the exporter's default conversion)."""
    x, y, z = v
    return [float(x), float(z), float(-y)]


def from_gltf_axes(v):
    """glTF's +Y up to Blender's +Z up (the exporter's default conversion)."""
    v = np.asarray(v)
    return np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)
