"""Command line: ``python -m furgen --preset bear --out DIR`` writes the textures as PNG plus params.json."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .mip import mip_chain
from .params import SPECS, FurParams, Param
from .presets import PRESET_DESCRIPTIONS, PRESETS, read_preset
from .raster import generate


def _per_strand(text: str) -> Param:
    """'0.5' (fixed), 'uniform:LO:HI', 'normal:MEAN:STD', 'lognormal:MEDIAN:SIGMA' or 'texture:FILE.npy:LO:HI'."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            return Param.fixed(float(parts[0]))
        kind = parts[0]
        if kind in ("uniform", "normal", "lognormal") and len(parts) == 3:
            return getattr(Param, kind)(float(parts[1]), float(parts[2]))
        if kind == "texture" and len(parts) == 4:
            return Param.texture(np.load(parts[1]), float(parts[2]), float(parts[3]))
    except (ValueError, OSError) as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    raise argparse.ArgumentTypeError(f"cannot read {text!r}: use N, uniform:LO:HI, normal:MEAN:STD, "
                                     "lognormal:MEDIAN:SIGMA or texture:FILE.npy:LO:HI")


def _color(text: str):
    try:
        rgb = tuple(float(c) for c in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not R,G,B") from None
    if len(rgb) != 3:
        raise argparse.ArgumentTypeError(f"{text!r} is not R,G,B")
    return rgb


def build_parser() -> argparse.ArgumentParser:
    presets = "; ".join(f"{k}: {v}" for k, v in PRESET_DESCRIPTIONS.items())
    ap = argparse.ArgumentParser(
        prog="python -m furgen",
        description="Generate shell-and-fin fur textures (slices, fin, colour map, mip levels, lighting lookup).",
        epilog="Per-strand parameters take N, uniform:LO:HI, normal:MEAN:STD, lognormal:MEDIAN:SIGMA or "
               "texture:FILE.npy:LO:HI (a 2-D array in [0, 1] mapped onto LO..HI). Values outside a "
               "parameter's range are clipped after drawing.")
    ap.add_argument("--preset", choices=sorted(PRESETS), help=f"start from a preset ({presets})")
    ap.add_argument("--params", type=Path, help="start from a params.json written by an earlier run (reproduces it), "
                                                "or from a preset file (the add-on's user presets, furgen/presets.json's format)")
    ap.add_argument("--seed", type=int, default=None, help="random seed (default 0, or the one in --params)")
    ap.add_argument("--out", type=Path, required=True, help="output folder")
    ap.add_argument("--no-mips", action="store_true", help="skip writing mip levels")
    for name, spec in SPECS.items():
        rng = f"{spec.low:g} to {spec.high:g} {spec.unit}"
        if spec.per_strand:
            kw = dict(type=_per_strand, metavar="VALUE", help=f"{spec.help} [{rng}]")
        elif spec.color:
            kw = dict(type=_color, metavar="R,G,B", help=f"{spec.help} [{rng}]")
        else:
            kw = dict(type=int if spec.integer else float, help=f"{spec.help} [{rng}]")
        ap.add_argument("--" + name.replace("_", "-"), dest=name, default=None, **kw)
    return ap


def _png(path: Path, rgba: np.ndarray) -> None:
    from PIL import Image  # only the CLI needs Pillow

    # Arrays store row 0 at v = 0 (Blender's order); PNG rows run top-down.
    data = np.round(np.clip(rgba[::-1], 0.0, 1.0) * 255.0).astype(np.uint8)
    Image.fromarray(data, "RGBA").save(path, optimize=False, compress_level=6)


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    seed = 0
    base = FurParams()
    if args.params:
        try:
            text = args.params.read_text(encoding="utf-8")
            saved = json.loads(text)
            if isinstance(saved, dict) and "params" in saved:   # an earlier run's params.json
                base = FurParams.from_json(saved["params"])
                seed = saved.get("seed", 0)
            else:                                               # a preset: {name: {"params", ...}}
                base = read_preset(text)[1]
        except (OSError, UnicodeDecodeError, ValueError, TypeError) as e:
            print(f"furgen: error: --params {args.params}: {e}", file=sys.stderr)
            return 2
    elif args.preset:
        base = PRESETS[args.preset]
    if args.seed is not None:
        seed = args.seed
    changes = {k: getattr(args, k) for k in SPECS if getattr(args, k) is not None}
    try:
        params = base.replace(**changes)
        tex = generate(params, rng=seed)
    except ValueError as e:
        print(f"furgen: error: {e}", file=sys.stderr)
        return 2
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    for k, level in enumerate(tex.shells):
        _png(out / f"shell_{k:03d}.png", level)
    _png(out / "fin.png", tex.fin)
    _png(out / "color.png", tex.color)
    _png(out / "lut.png", tex.lut)
    if not args.no_mips:
        for k, stack in enumerate(mip_chain(tex.shells)[1:], start=1):
            for j, level in enumerate(stack):
                _png(out / f"shell_{j:03d}_mip{k}.png", level)
        for k, level in enumerate(mip_chain(tex.fin)[1:], start=1):
            _png(out / f"fin_mip{k}.png", level)
    # "lean": the mean lean the textures leave out, for the renderer's shell shear (not read back)
    (out / "params.json").write_text(json.dumps({"seed": seed, "params": params.to_json(), "lean": tex.lean.tolist()},
                                                indent=1), encoding="utf-8")
    print(f"furgen: {params.shells} slices of {params.resolution}^2, {len(tex.strands)} hairs -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
