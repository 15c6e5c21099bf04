"""Break Pelt on purpose, one plausible bug at a time, and check that the tests meant to catch it fail.

    python scripts/probes.py [NAME ...]        (make probes; a few minutes a probe, CI does not run it)

Each probe copies the repository to a scratch folder (without its virtual environments), applies one
textual change, runs the named tests there with this Python, and passes when they fail. A probe whose
change no longer applies (the code moved) is reported as stale, which also fails the run.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Probe:
    name: str
    file: str
    old: str
    new: str
    tests: tuple


PROBES = [
    # --- where hairs land and how they are drawn -----------------------------------------------------
    Probe("hair half a texel off", "furgen/raster.py",
          "            bx = np.floor(cx[s] - 0.5)\n            by = np.floor(cy[s] - 0.5)\n            dx = bx[:, None] + o + 0.5 - cx[s][:, None]",
          "            bx = np.floor(cx[s] - 0.5)\n            by = np.floor(cy[s] - 0.5)\n            dx = bx[:, None] + o + 1.0 - cx[s][:, None]",
          ("tests/test_furgen.py::test_a_hair_lands_where_it_is",)),
    Probe("wide hair ramp half a texel thin", "furgen/raster.py",
          "np.sqrt(np.maximum(r2 - 1.0 / 12.0, 0.0)) + 0.5", "np.sqrt(np.maximum(r2 - 1.0 / 12.0, 0.0))",
          ("tests/test_furgen.py::test_wide_hair_has_the_disc_profile",)),
    Probe("row blocks skip half", "furgen/raster.py",
          "                for r0 in range(0, 2 * k, rows):", "                for r0 in range(0, k, rows):",
          ("tests/test_furgen.py::test_wide_hair_has_the_disc_profile",)),
    Probe("wide fin path skips half", "furgen/raster.py",
          "        o = np.arange(-k + 1, k + 1)\n        step = max(1, _BLOCK // (2 * k))",
          "        o = np.arange(-k + 1, k + 1) if k <= _BIG_RADIUS else np.arange(-k + 1, 1)\n        step = max(1, _BLOCK // (2 * k))",
          ("tests/test_furgen.py::test_fin_strip_draws_a_hair_its_width",)),
    Probe("secondary highlight sign", "furgen/lut.py",
          "theta_l + theta_v - 2.0 * SECONDARY_SHIFT", "theta_l + theta_v + 2.0 * SECONDARY_SHIFT",
          ("tests/test_furgen.py::test_lut_secondary_highlight_is_shifted_towards_the_root",)),
    Probe("mean lean left in the textures", "furgen/strands.py",
          "        shear=mean_lean(length, tilt, azimuth),", "        shear=np.zeros(2),",
          ("tests/test_furgen.py::test_mean_lean_is_taken_out_of_the_textures_and_reported",)),
    # --- which slice each shell shows -----------------------------------------------------------------
    Probe("shell one slice low", "addon/geometry.py",
          "    height = t.math(\"DIVIDE\", t.math(\"ADD\", sigma, 1.0), float(slices))",
          "    height = t.math(\"DIVIDE\", sigma, float(slices))",
          ("tests/test_geometry.py::test_each_shell_shows_its_own_slice",
           "tests/test_materials.py::test_each_shell_shows_its_slice_in_the_render")),
    Probe("material reads the slice above", "shaders/materials.py",
          "    slice_index = t.math(\"SUBTRACT\", t.math(\"ROUND\", t.math(\"MULTIPLY\", height, float(slices))), 1.0)",
          "    slice_index = t.math(\"ROUND\", t.math(\"MULTIPLY\", height, float(slices)))",
          ("tests/test_materials.py::test_each_shell_shows_its_slice_in_the_render",)),
    Probe("material reads the slice below", "shaders/materials.py",
          "    slice_index = t.math(\"SUBTRACT\", t.math(\"ROUND\", t.math(\"MULTIPLY\", height, float(slices))), 1.0)",
          "    slice_index = t.math(\"SUBTRACT\", t.math(\"ROUND\", t.math(\"MULTIPLY\", height, float(slices))), 2.0)",
          ("tests/test_materials.py::test_each_shell_shows_its_slice_in_the_render",)),
    Probe("shells drawn bottom up", "furgen/shells.py",
          "        j = int(np.argmax(gap))       # argmax takes the first of equal gaps: the lower slice",
          "        j = k",
          ("tests/test_furgen.py::test_draw_order_is_nested_and_spreads_shells",
           "tests/test_geometry.py::test_shells_sit_at_slice_heights_leaning_along_the_hair")),
    Probe("weights uniform", "addon/geometry.py",
          "    weight = t.math(\"MULTIPLY\", is_active, t.math(\"ADD\", t.math(\"MULTIPLY\", keep, gap), t.math(\"MULTIPLY\", inherit, below(\"pelt_gap\"))))",
          "    weight = t.math(\"MULTIPLY\", is_active, t.math(\"DIVIDE\", float(slices), count))",
          ("tests/test_geometry.py::test_each_shell_shows_its_own_slice",)),
    Probe("shell coming in at full strength", "addon/geometry.py",
          "    keep = t.math(\"SUBTRACT\", 1.0, t.math(\"MULTIPLY\", is_incoming, t.math(\"SUBTRACT\", 1.0, frac)))",
          "    keep = 1.0",
          ("tests/test_geometry.py::test_auto_shell_count_follows_camera_distance",
           "tests/test_animation.py::test_no_shell_pops_as_the_count_changes")),
    Probe("coverage compounded per texel", "shaders/materials.py",
          "    rest = t.math(\"POWER\", t.math(\"MAXIMUM\", t.math(\"SUBTRACT\", 1.0, union), 1e-4), share)",
          "    rest = t.math(\"POWER\", t.math(\"MAXIMUM\", t.math(\"SUBTRACT\", 1.0, coverage), 1e-4), t.math(\"MAXIMUM\", t.math(\"SUBTRACT\", weight, 1.0), 0.0))",
          ("tests/test_materials.py::test_fewer_shells_keep_the_coats_coverage",)),
    # --- lights and the sheen -------------------------------------------------------------------------
    Probe("every light reads red", "shaders/materials.py",
          "[(\"v\", \"OBJECT\", light, f\"data.color[{i}]\")]", "[(\"v\", \"OBJECT\", light, \"data.color[0]\")]",
          ("tests/test_materials.py::test_lights_group_follows_each_light_with_simple_drivers",)),
    Probe("hidden lights still shine", "shaders/materials.py",
          "(\"h\", \"OBJECT\", light, \"hide_render\")], \"e * (1 - h)\")", "(\"h\", \"OBJECT\", light, \"hide_render\")], \"e\")",
          ("tests/test_materials.py::test_lights_group_follows_each_light_with_simple_drivers",)),
    Probe("sheen ignores shadows", "addon/props.py",
          "sheen_shadowing: FloatProperty(name=\"Sheen in Shadow\", default=1.0,",
          "sheen_shadowing: FloatProperty(name=\"Sheen in Shadow\", default=0.0,",
          ("tests/test_materials.py::test_sheen_obeys_shadows",)),
    Probe("filtered lookup texture", "shaders/materials.py",
          "    size = float(lut_image.size[0])\n",
          "    size = float(lut_image.size[0])\n"       # one filtered tap at the continuous coordinate
          "    uv = t.node(\"ShaderNodeCombineXYZ\")\n"
          "    t.link(t.math(\"MULTIPLY_ADD\", u, 0.5, 0.5), uv.inputs[\"X\"])\n"
          "    t.link(t.math(\"MULTIPLY_ADD\", v, 0.5, 0.5), uv.inputs[\"Y\"])\n"
          "    tex = t.node(\"ShaderNodeTexImage\", image=lut_image, interpolation=\"Linear\", extension=\"EXTEND\")\n"
          "    t.link(uv.outputs[0], tex.inputs[\"Vector\"])\n"
          "    return tex.outputs[\"Color\"]\n",
          ("tests/test_materials.py::test_no_pixel_pattern_in_eevee",)),
    Probe("coat without a lookup texture of its own", "addon/fur.py",
          "    s.lut = B.bake_lut(_label(fur), params.lut_size, s.shininess, existing=lut)",
          "    s.lut = None if not M.scene_lights(scene) else B.bake_lut(_label(fur), params.lut_size, s.shininess, existing=lut)",
          ("tests/test_materials.py::test_sheen_shows_whichever_comes_first",)),
    Probe("interface rebuilt from scratch", "shaders/nodetree.py",
          "    if have != want:\n        tree.interface.clear()", "    if True:\n        tree.interface.clear()",
          ("tests/test_materials.py::test_sheen_shows_whichever_comes_first",)),
    Probe("Cycles too few bounces", "addon/fur.py", "    need = 2 * shells + 16", "    need = shells + 8",
          ("tests/test_materials.py::test_cycles_gets_enough_transparent_bounces",
           "tests/test_materials.py::test_fewer_shells_keep_the_coats_coverage")),
    Probe("Cycles shades fins like EEVEE does", "shaders/materials.py",
          "    shell = t.math(\"SUBTRACT\", 1.0, I[\"Is Fin\"])", "    shell = 1.0",
          ("tests/test_materials.py::test_eevee_and_cycles_agree_in_linear_light",)),
    # --- per-area control -----------------------------------------------------------------------------
    Probe("length map only masks", "addon/geometry.py",
          "t.vmath(\"SCALE\", lean, scale=t.math(\"MULTIPLY\", I[\"Height\"], length))",
          "t.vmath(\"SCALE\", lean, scale=I[\"Height\"])",
          ("tests/test_geometry.py::test_length_map_scales_the_height",)),
    # --- datablocks -----------------------------------------------------------------------------------
    Probe("stale images kept", "addon/fur.py",
          "    check_cycles_bounces(context.scene, fur)\n    _drop_orphans(before)",
          "    check_cycles_bounces(context.scene, fur)",
          ("tests/test_geometry.py::test_resizing_a_coat_leaves_no_stale_images",)),
    Probe("shared datablocks edited in place", "addon/fur.py",
          "    return any(item in owned(o) for o in holders() if o != fur)", "    return False",
          ("tests/test_geometry.py::test_identical_coats_share_and_part_when_one_changes",
           "tests/test_geometry.py::test_sharing_never_depends_on_names")),
    Probe("images not packed", "addon/bake.py", "    im.update()\n    im.pack()", "    im.update()",
          ("tests/test_geometry.py::test_coat_renders_the_same_without_pelt_installed",)),
    # --- a coat that animates cleanly -----------------------------------------------------------------
    Probe("renders adapt per frame", "addon/props.py",
          "items=STABLE_MODES, default=\"RENDERS\"", "items=STABLE_MODES, default=\"OFF\"",
          ("tests/test_geometry.py::test_stable_topology_over_a_camera_move_in_renders",
           "tests/test_geometry.py::test_stable_topology_under_an_armature",
           "tests/test_animation.py::test_motion_blur_follows_the_skin")),
    Probe("stable count a fixed maximum", "addon/fur.py",
          "        count = furgen.stable_count(needs[f.name], _baked_slices(f)) if needs[f.name] else 0",
          "        count = _baked_slices(f)",
          ("tests/test_geometry.py::test_stable_topology_over_a_camera_move_in_renders",)),
    Probe("shot never re-measured", "addon/handlers.py",
          "    if stale:\n        fur.scan_shot(scene, stale)", "    if False:\n        fur.scan_shot(scene, stale)",
          ("tests/test_geometry.py::test_stable_count_follows_shot_changes",)),
    # --- the README ---------------------------------------------------------------------------------
    # --- export ------------------------------------------------------------------------------------
    Probe("export alpha without the union's share", "furgen/export.py",
          "    rest = np.power(np.maximum(1.0 - np.asarray(union, np.float64), _T_FLOOR), fill)",
          "    rest = 1.0",
          ("tests/test_furgen_export.py::test_shell_textures_keep_the_coats_coverage_at_any_count",)),
    Probe("export materials opaque", "addon/gltf.py",
          "    links.new(tex.outputs[\"Alpha\"], bsdf.inputs[\"Alpha\"])",
          "    pass",
          ("tests/test_export.py::test_export_names_a_texture_for_every_shell_and_blends",)),
    Probe("export shells wear each other's images", "addon/gltf.py",
          "    slot = np.where(fin, len(drawn), np.searchsorted(drawn, slice_of))",
          "    slot = np.where(fin, len(drawn), len(drawn) - 1 - np.searchsorted(drawn, slice_of))",
          ("tests/test_export.py::test_export_names_a_texture_for_every_shell_and_blends",)),
    Probe("export sheen averaged over every direction", "addon/gltf.py",
          "X.sheen_average(pixels(s.lut), _tilt(tangent, normal))",
          "float((pixels(s.lut)[..., 1] + 0.5 * pixels(s.lut)[..., 2]).mean())",   # every direction alike
          ("tests/test_export.py::test_reimported_export_is_still_fur",)),
    # --- curves and the one hair direction --------------------------------------------------------
    Probe("direction field in object space", "addon/geometry.py",
          "    on_skin = t.vmath(\"ADD\", t.vmath(\"SCALE\", dpdu, scale=ux), t.vmath(\"SCALE\", dpdv, scale=uy))",
          "    on_skin = t.vmath(\"ADD\", (0.0, -1.0, 0.0), (0.0, 0.0, 0.0))",
          ("tests/test_curves.py::test_one_hair_direction_on_uv_islands_turned_apart",)),
    Probe("curves without the coat's lean", "addon/curves.py",
          "mix(skin[\"pos\"]), mix(skin[\"lift\"]))",
          "mix(skin[\"pos\"]), mix(skin[\"normal\"]) * params.max_height)",
          ("tests/test_curves.py::test_each_curve_is_its_strand_in_length_and_thickness",
           "tests/test_curves.py::test_one_hair_direction_on_uv_islands_turned_apart")),
    Probe("curves miss the last tile", "furgen/curves.py",
          "    ni, nj = i1 - i0 + 1, j1 - j0 + 1",
          "    ni, nj = i1 - i0, j1 - j0 + 1",
          ("tests/test_curves.py::test_curve_count_follows_density_and_the_local_uv_area",)),
    Probe("curve radius is the thickness", "addon/curves.py",
          "\"radius\": sub.thickness(t) / 2.0",
          "\"radius\": sub.thickness(t)",
          ("tests/test_curves.py::test_each_curve_is_its_strand_in_length_and_thickness",)),
    Probe("curves follow a UV sliver across the body", "furgen/curves.py",
          "    flat *= np.where(reach > allowed, allowed / np.maximum(reach, 1e-300), 1.0)[:, None, None]\n", "",
          ("tests/test_furgen_curves.py::test_a_curve_follows_a_mild_uv_stretch_but_not_a_sliver_across_the_body",)),
    Probe("curves refuse any UV stretch", "furgen/curves.py",
          "    allowed = max_stretch * np.linalg.norm(delta, axis=-1).max(axis=1)",
          "    allowed = np.linalg.norm(delta, axis=-1).max(axis=1)",
          ("tests/test_furgen_curves.py::test_a_curve_follows_a_mild_uv_stretch_but_not_a_sliver_across_the_body",)),
    Probe("resolved fringe not recorded", "benchmarks/tradeoff.py",
          '"fringe_iou": iou, "fringe_iou_16": resolved})', '"fringe_iou": iou, "fringe_iou_16": None})',
          ("tests/test_tradeoff.py::test_tradeoff_quick_run_measures_every_configuration",)),
    Probe("fins ignore their chord weight", "shaders/materials.py",
          '    t.link(t.math("SUBTRACT", 1.0, t.math("POWER", clear, weight), clamp=True), shade.inputs["Coverage"])',
          '    t.link(tex.outputs["Alpha"], shade.inputs["Coverage"])',
          ("tests/test_materials.py::test_a_fin_stands_for_its_chord_weight_of_optical_depths",)),
    Probe("a missing chord weight hides the fins", "shaders/materials.py",
          '    weight = t.math("ADD", weight, t.math("LESS_THAN", weight, 1e-6))\n', "",
          ("tests/test_materials.py::test_a_fin_stands_for_its_chord_weight_of_optical_depths",)),
    Probe("chord weight linear in the radius", "addon/geometry.py",
          '    root = t.math("SQRT", radius)', "    root = radius",
          ("tests/test_geometry.py::test_fins_weigh_the_grazing_chord_by_the_skins_curvature",)),
    Probe("chord weight not normalised", "addon/geometry.py",
          '    return t.math("DIVIDE", root, t.math("MAXIMUM", mean.outputs["Mean"], 1e-12))', "    return root",
          ("tests/test_geometry.py::test_fins_weigh_the_grazing_chord_by_the_skins_curvature",)),
    Probe("curves made on the deformed skin", "addon/curves.py",
          "    skin = _measured_skin(fur, at_rest=bound(fur))", "    skin = _measured_skin(fur, at_rest=False)",
          ("tests/test_curves.py::test_curves_made_on_a_deformed_surface_stand_on_it_deformed_once",)),
    Probe("surface left at rest by the conversion", "addon/curves.py",
          "        for m in mods:\n            m.show_viewport = True\n", "",
          ("tests/test_curves.py::test_curves_made_on_a_deformed_surface_stand_on_it_deformed_once",)),
    Probe("curves ignore the UV distortion", "addon/curves.py",
          "    jac = C.triangle_jacobians(tri_pos, tri_uv)[tri]",
          "    jac = np.repeat(np.eye(2, 3)[None] * params.tile_size, len(tri), axis=0)",
          ("tests/test_curves.py::test_tips_land_where_the_shells_draw_them",)),
    # --- fur shadows and camera culling -------------------------------------------------------------------
    Probe("proxy shadows its own coat", "shaders/materials.py",
          "    mat.use_backface_culling_shadow = True\n", "    mat.use_backface_culling_shadow = False\n",
          ("tests/test_shadows.py::test_proxy_is_one_inside_out_shell_at_half_height_seen_by_shadows_only",
           "tests/test_shadows.py::test_proxy_shadows_the_ground_not_the_coat")),
    Probe("proxy shadows its coat in Cycles", "shaders/materials.py",
          "    t.link(t.node(\"ShaderNodeBsdfTransparent\").outputs[0], mix.inputs[1])\n    t.link(t.node(\"ShaderNodeBsdfDiffuse\").outputs[0], mix.inputs[2])",
          "    t.link(t.node(\"ShaderNodeBsdfTransparent\").outputs[0], mix.inputs[2])\n    t.link(t.node(\"ShaderNodeBsdfDiffuse\").outputs[0], mix.inputs[1])",
          ("tests/test_shadows.py::test_proxy_shadows_the_ground_not_the_coat[CYCLES]",)),
    Probe("proxy on the skin", "addon/geometry.py",
          "PROXY_HEIGHT = 0.5 ", "PROXY_HEIGHT = 0.0 ",
          ("tests/test_shadows.py::test_proxy_is_one_inside_out_shell_at_half_height_seen_by_shadows_only",
           "tests/test_shadows.py::test_proxy_shadows_the_ground_not_the_coat[EEVEE]")),
    Probe("remove forgets the proxy", "addon/fur.py",
          "    _drop_proxy(fur)\n    items = owned(fur)", "    items = owned(fur)",
          ("tests/test_shadows.py::test_modes_switch_cleanly_and_remove_leaves_nothing",)),
    Probe("export bakes the coat's own proxy", "addon/fur.py",
          "    copy.pelt.shadow_proxy = copy.pelt.shadow_material = None   # the coat's own proxy stays where it is\n", "",
          ("tests/test_shadows.py::test_bake_keeps_the_proxy_as_a_mesh_and_export_leaves_it_alone",)),
    Probe("culling keeps the back, drops the front", "addon/geometry.py",
          "    facing = t.math(\"GREATER_THAN\", t.vmath(\"DOT_PRODUCT\", normal, view, out=\"Value\")",
          "    facing = t.math(\"LESS_THAN\", t.vmath(\"DOT_PRODUCT\", normal, view, out=\"Value\")",
          ("tests/test_shadows.py::test_camera_culling_keeps_every_face_the_camera_can_see",
           "tests/test_shadows.py::test_camera_culling_leaves_the_picture_as_it_was")),
    Probe("culling without the fur's reach", "addon/geometry.py",
          "        return t.math(\"LESS_THAN\", t.math(\"ABSOLUTE\", coord), t.math(\"ADD\", t.math(\"MULTIPLY\", depth, tan), slack))",
          "        return t.math(\"LESS_THAN\", t.math(\"ABSOLUTE\", coord), t.math(\"MULTIPLY\", t.math(\"MULTIPLY\", depth, tan), 0.5))",
          ("tests/test_shadows.py::test_camera_culling_leaves_the_picture_as_it_was",)),
    Probe("culling in stable renders", "addon/geometry.py",
          "                t.math(\"MULTIPLY\", t.math(\"SUBTRACT\", 1.0, mode_on), t.math(\"GREATER_THAN\", I[\"Focal Pixels\"], 0.0)))",
          "                t.math(\"GREATER_THAN\", I[\"Focal Pixels\"], 0.0))",
          ("tests/test_shadows.py::test_camera_culling_keeps_every_face_the_camera_can_see",)),
    Probe("old files lose their fur shadows", "addon/handlers.py",
          "        if not f.pelt.is_property_set(\"fur_shadows\"):", "        if False:",
          ("tests/test_shadows.py::test_files_from_before_fur_shadows_keep_their_look",)),
    Probe("new coats read as old files", "addon/fur.py",
          "        s.fur_shadows = s.fur_shadows   # set, not defaulted", "        pass   # set, not defaulted",
          ("tests/test_shadows.py::test_files_from_before_fur_shadows_keep_their_look",)),
    Probe("comb fixed in object space", "addon/geometry.py",   # (sideways: a head turn about z keeps "down")
          "    on_skin = t.vmath(\"ADD\", t.vmath(\"SCALE\", dpdu, scale=ux), t.vmath(\"SCALE\", dpdv, scale=uy))",
          "    on_skin = t.vmath(\"ADD\", (0.0, -1.0, 0.0), (0.0, 0.0, 0.0))",
          ("tests/test_animation.py::test_the_hair_direction_turns_with_the_head",)),
    Probe("preset menu does nothing", "addon/props.py",
          "    preset: EnumProperty(name=\"Preset\", items=_presets, update=_preset,", "    preset: EnumProperty(name=\"Preset\", items=_presets,",
          ("tests/test_geometry.py::test_choosing_a_preset_changes_the_coat",)),
    Probe("preset keeps the old strands", "addon/fur.py",
          "        _take_preset(s, params, params, {})\n", "        s.height = params.max_height\n",
          ("tests/test_geometry.py::test_choosing_a_preset_changes_the_coat",)),
    # --- the artist's workflow ---------------------------------------------------------------------------
    Probe("strand settings ignored", "addon/fur.py",
          "    strands = SP.params(settings) if settings.strand_settings else {}", "    strands = {}",
          ("tests/test_workflow.py::test_every_mode_of_a_strand_parameter_reaches_furgen",)),
    Probe("the azimuth does not comb", "addon/fur.py",
          "    if name == \"azimuth\":", "    if False:",
          ("tests/test_workflow.py::test_the_azimuths_mean_is_the_comb_and_turns_the_coat_at_once",)),
    Probe("tile size stops at the modifier", "addon/fur.py",
          "density=settings.density, tile_size=settings.tile_size, shininess", "density=settings.density, shininess",
          ("tests/test_workflow.py::test_tile_size_reaches_furgen_and_keeps_the_texels_their_size_on_the_surface",)),
    Probe("8-bit slice depths off by a level", "furgen/shells.py",
          "    depth = -np.log(np.maximum(1.0 - np.arange(256) / 255.0, 1e-4))", "    depth = -np.log(np.maximum(1.0 - np.arange(256) / 256.0, 1e-4))",
          ("tests/test_furgen.py::test_slice_depths_of_8bit_codes_equal_the_texel_by_texel_mean",)),
    Probe("a rebake per slider step", "addon/live.py",
          "    _pending[key] = (fur.name, (time.monotonic() if now is None else now) + delay, force)",
          "    _pending[key] = (fur.name, (time.monotonic() if now is None else now), force)",
          ("tests/test_workflow.py::test_strand_settings_rebake_by_themselves_debounced_and_in_steps",)),
    Probe("a colour change rebuilds the coat", "addon/fur.py",
          "    M.apply_look(fur, material_settings(fur.pelt))\n    mod = fur.modifiers.get(\"Pelt\")",
          "    build(bpy.context, fur, force=True)\n    mod = fur.modifiers.get(\"Pelt\")",
          ("tests/test_workflow.py::test_only_the_work_a_change_needs_is_redone_with_two_coats_sharing",)),
    Probe("lookup texture rebaked every build", "addon/fur.py",
          "    if s.lut_key == key and s.lut is not None and s.lights is not None:\n        return\n", "",
          ("tests/test_workflow.py::test_only_the_work_a_change_needs_is_redone_with_two_coats_sharing",)),
    Probe("undo leaves the new pixels", "addon/handlers.py",
          "             (\"undo_post\", pelt_undone), (\"redo_post\", pelt_undone))", "             )",
          ("tests/test_workflow.py::test_undo_and_redo_bring_back_the_settings_and_the_pixels",)),
    Probe("preset look applied unchecked", "addon/presets.py",
          "            raise ValueError(f\"preset '{name}': {key}={value!r} is out of range", "            pass  # (f\"preset '{name}': {key}={value!r} is out of range",
          ("tests/test_workflow.py::test_a_garbage_preset_file_is_refused_and_leaves_the_scene_unchanged",)),
    Probe("add fur on the active mesh only", "addon/operators.py",
          "            out.append(obj)\n    return out", "            out.append(obj)\n    return out[:1]",
          ("tests/test_workflow.py::test_add_fur_works_on_every_selected_mesh_and_updates_on_a_second_call",)),
    Probe("a linked surface accepted", "addon/fur.py",
          "    if obj.library is not None:", "    if False:",
          ("tests/test_workflow.py::test_a_library_linked_surface_is_refused_and_its_override_gets_fur",)),
    Probe("comb paint starts flat", "addon/operators.py",
          "            rgba = np.array([0.5 + 0.5 * math.cos(s.comb_angle), 0.5 + 0.5 * math.sin(s.comb_angle), 0.5, 1.0], np.float32)",
          "            rgba = np.array([0.5, 0.5, 0.5, 1.0], np.float32)",
          ("tests/test_workflow.py::test_paint_comb_starts_from_the_comb_angle_and_the_painted_direction_leans_the_coat",)),
    Probe("panel hides a setting", "addon/panel.py",
          "    for key in (\"density\", \"resolution\", \"slices\", \"seed\", \"texture_lod\", \"color_variation\"):",
          "    for key in (\"density\", \"resolution\", \"slices\", \"seed\", \"texture_lod\"):",
          ("tests/test_workflow.py::test_the_panel_shows_every_setting_and_only_the_fields_a_mode_needs",)),
    # --- fur that moves --------------------------------------------------------------------------------
    Probe("a motion modifier on every coat", "addon/fur.py",
          "    if not parts:\n        if mod is not None:\n            fur.modifiers.remove(mod)",
          "    if False:\n        if mod is not None:\n            fur.modifiers.remove(mod)",
          ("tests/test_motion.py::test_no_motion_costs_nothing_and_the_modifier_comes_and_goes_with_the_settings",)),
    Probe("the surface vertex index always dropped", "addon/geometry.py",
          "    t.link(_switch(t, \"GEOMETRY\", I[\"Motion\"], _remove(t, skin, (A.VERTEX,)), skin), go.inputs[\"Skin\"])",
          "    t.link(_remove(t, skin, (A.VERTEX,)), go.inputs[\"Skin\"])",
          ("tests/test_motion.py::test_droop_bends_the_tips_down_along_the_skin_roots_stay_and_the_sheen_follows",)),
    Probe("explicit Euler spring", "addon/motion.py",
          "    denom = t.math(\"ADD\", t.math(\"ADD\", 1.0, t.math(\"MULTIPLY\", c, dt)), t.math(\"MULTIPLY\", k, t.math(\"MULTIPLY\", dt, dt)))",
          "    denom = 1.0",
          ("tests/test_motion.py::test_inertia_lags_and_settles_as_the_numpy_spring_does",)),
    Probe("inertia in object space", "addon/motion.py",
          "    pos_w = _xform_point(t, world, t.node(\"GeometryNodeInputPosition\").outputs[0])",
          "    pos_w = t.node(\"GeometryNodeInputPosition\").outputs[0]",
          ("tests/test_motion.py::test_inertia_lags_and_settles_as_the_numpy_spring_does",)),
    Probe("motion not held within the fur height", "addon/motion.py",
          "    held = t.vmath(\"SCALE\", tip, scale=t.math(\"DIVIDE\", t.math(\"MINIMUM\", size, at(\"pelt_m_limit\", \"FLOAT\")), t.math(\"MAXIMUM\", size, 1e-12)))",
          "    held = tip",
          ("tests/test_motion.py::test_motion_stays_finite_and_within_the_fur_height",)),
    Probe("droop and wind dropped under inertia", "addon/motion.py",
          "        points = G._store(t, points, \"pelt_m_tip\", t.vmath(\"ADD\", at(\"pelt_m_tip\"), lag), \"FLOAT_VECTOR\", \"POINT\")",
          "        points = G._store(t, points, \"pelt_m_tip\", lag, \"FLOAT_VECTOR\", \"POINT\")",
          ("tests/test_motion.py::test_droop_and_wind_add_to_inertia_and_the_state_holds_only_the_springs",)),
    Probe("an old coat's group kept under motion", "addon/fur.py",
          "        if wrapper is not None and wrapper.node_group is not None and \"Motion\" not in wrapper.node_group.interface.items_tree:",
          "        if False:",
          ("tests/test_motion.py::test_a_coat_from_before_motion_gets_todays_group_when_it_asks_for_motion",)),
    Probe("wind frozen in time", "addon/motion.py",
          "        t.link(t.math(\"MULTIPLY\", time, I[\"Gust Speed\"]), noise.inputs[\"W\"])", "        pass",
          ("tests/test_motion.py::test_wind_moves_neighbours_together_and_changes_over_time",)),
    Probe("no restart on a new vertex count", "addon/motion.py",
          "    restart = warn.outputs[\"Show\"]", "    restart = False",
          ("tests/test_motion.py::test_a_changed_vertex_count_restarts_the_motion_with_a_warning",)),
    Probe("motion baked beside the file", "addon/fur.py",
          "        mod.bake_target = \"PACKED\"", "        mod.bake_target = \"DISK\"",
          ("tests/test_motion.py::test_a_baked_frame_renders_alone_without_pelt_as_it_played",)),
    Probe("README script without the enable line", "README.md",
          "addon_utils.enable(\"bl_ext.user_default.pelt\", default_set=True)   # the bpy module starts with it off\n", "",
          ("tests/test_readme.py",)),
]


def run_probe(probe: Probe) -> tuple[str, float]:
    scratch = Path(tempfile.mkdtemp(prefix="pelt-probe-"))
    start = time.perf_counter()
    try:
        shutil.copytree(ROOT, scratch / "pelt", ignore=shutil.ignore_patterns(".venv", ".venv-*", ".git", "dist", "out", "__pycache__"))
        target = scratch / "pelt" / probe.file
        text = target.read_text(encoding="utf-8")
        if text.count(probe.old) != 1:
            return "stale (the code it breaks has moved)", 0.0
        target.write_text(text.replace(probe.old, probe.new), encoding="utf-8")
        r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *probe.tests],
                           cwd=scratch / "pelt", capture_output=True, text=True, timeout=3600)
        caught = r.returncode == 1   # tests failed (2 and up: the run itself broke, which catches nothing)
        return ("caught" if caught else f"MISSED (pytest exit {r.returncode})"), time.perf_counter() - start
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def main(argv):
    chosen = [p for p in PROBES if not argv or p.name in argv]
    if argv and len(chosen) != len(argv):
        print(f"probes: unknown names; have {[p.name for p in PROBES]}", file=sys.stderr)
        return 2
    bad = 0
    for probe in chosen:
        verdict, seconds = run_probe(probe)
        bad += verdict != "caught"
        print(f"{verdict:40s} {seconds:6.0f} s  {probe.name}  ({', '.join(t.split('::')[-1] for t in probe.tests)})", flush=True)
    print(f"probes: {len(chosen) - bad} of {len(chosen)} caught")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
