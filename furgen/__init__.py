"""FurGen: procedural shell-and-fin fur textures from an explicit strand model (numpy only, no bpy).

>>> import furgen
>>> tex = furgen.generate(furgen.PRESETS["velvet"].replace(resolution=64), rng=1)
>>> tex.shells.shape
(16, 64, 64, 4)
"""

from .lut import anisotropic_lut, kajiya_kay
from . import motion
from .mip import downsample, mip_chain
from .params import GIB, SPECS, FurParams, Param, ParamSpec
from .presets import PRESET_DESCRIPTIONS, PRESETS, PRESETS_FILE, preset, preset_text, read_preset
from .raster import FurTextures, estimate_bytes, fin_height_texels, generate, generate_steps, shell_heights
from .steps import run_steps, scaled
from .shells import draw_order, needed_shells, shell_fills, shell_weights, slice_depths, slice_depths_8bit, slice_of_height, stable_count
from .strands import Strands, blue_noise, mean_lean, place_strands
from .surface import coat_vertex_count, image_at_points, uv_density

__all__ = [
    "FurParams", "Param", "ParamSpec", "SPECS", "GIB",
    "Strands", "place_strands", "blue_noise", "mean_lean",
    "draw_order", "shell_weights", "shell_fills", "slice_depths", "slice_depths_8bit", "needed_shells", "slice_of_height", "stable_count",
    "FurTextures", "generate", "generate_steps", "estimate_bytes", "shell_heights", "fin_height_texels",
    "mip_chain", "downsample", "anisotropic_lut", "kajiya_kay",
    "PRESETS", "PRESET_DESCRIPTIONS", "PRESETS_FILE", "preset", "read_preset", "preset_text",
    "uv_density", "coat_vertex_count", "image_at_points", "motion", "run_steps", "scaled",
]
