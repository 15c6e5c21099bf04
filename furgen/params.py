"""Fur parameters, described once: units, ranges and defaults for validation, the CLI and the add-on."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Param", "FurParams", "SPECS", "ParamSpec", "GIB"]

GIB = 1 << 30


@dataclass(frozen=True)
class ParamSpec:
    """How one parameter is described, validated and shown."""

    name: str
    unit: str
    low: float
    high: float
    default: object
    help: str
    per_strand: bool = False  # may be fixed, random or texture-sampled
    integer: bool = False
    color: bool = False
    soft_high: float | None = None   # where a slider stops (the add-on's soft_max); typing may go to ``high``


SPECS: dict[str, ParamSpec] = {s.name: s for s in (
    ParamSpec("shells", "count", 1, 256, 32, "Slices baked into the shell textures: the most shells a coat can draw", integer=True),
    ParamSpec("resolution", "texels", 16, 4096, 512, "Texture size of one tile (a power of two)", integer=True),
    ParamSpec("max_height", "surface units", 0.0, 1e4, 0.08, "Height of the top shell above the skin"),
    ParamSpec("tile_size", "surface units", 1e-6, 1e6, 0.25, "Side of the square texture tile on the surface"),
    ParamSpec("density", "hairs per unit area", 0.0, 1e12, 96000.0, "Hairs per unit area of surface"),
    ParamSpec("thickness_base", "surface units", 0.0, 1e6, 0.0012, "Hair diameter at the root", per_strand=True, soft_high=0.01),
    ParamSpec("thickness_tip", "surface units", 0.0, 1e6, 0.0003, "Hair diameter at the tip", per_strand=True, soft_high=0.01),
    ParamSpec("length", "fraction of max_height", 0.0, 1.0, 1.0, "Hair length", per_strand=True),
    ParamSpec("tilt", "degrees", 0.0, 90.0, 0.0, "Angle of growth from the surface normal", per_strand=True),
    ParamSpec("azimuth", "degrees", -360.0, 360.0, 0.0, "Direction of the tilt in UV space (0 = +U, 90 = +V): the mean combs the coat, the rest spreads each hair", per_strand=True),
    ParamSpec("curl_radius", "surface units", 0.0, 1e6, 0.0, "Radius of the helix a curly hair winds around", per_strand=True, soft_high=0.05),
    ParamSpec("curl_turns", "turns", 0.0, 1000.0, 0.0, "Helix turns from root to tip", per_strand=True, soft_high=20.0),
    ParamSpec("shade", "fraction", 0.0, 1.0, 0.5, "Per-hair colour variation value", per_strand=True),
    ParamSpec("color_variation", "fraction", 0.0, 1.0, 0.3, "How much the shade value darkens a hair"),
    ParamSpec("root_color", "linear RGB", 0.0, 1.0, (0.09, 0.05, 0.03), "Colour at the root", color=True),
    ParamSpec("tip_color", "linear RGB", 0.0, 1.0, (0.35, 0.22, 0.12), "Colour at the tip", color=True),
    ParamSpec("shininess", "exponent", 1.0, 10000.0, 60.0, "Kajiya-Kay specular exponent: higher is a narrower sheen"),
    ParamSpec("lut_size", "texels", 8, 1024, 64, "Side of the anisotropic lighting lookup texture", integer=True),
    ParamSpec("memory_limit", "bytes", 1 << 20, 1 << 40, 2 * GIB, "Refuse settings whose output exceeds this", integer=True),
)}


def _range_error(name, value, spec: ParamSpec, extra=""):
    return ValueError(f"{name}={value!r} is out of range: allowed {spec.low:g} to {spec.high:g} {spec.unit}{extra}")


@dataclass(frozen=True, eq=False)
class Param:
    """A per-strand parameter: fixed, drawn from a distribution, or sampled from a texture.

    Build one with :meth:`fixed`, :meth:`uniform`, :meth:`normal`, :meth:`lognormal` or :meth:`texture`;
    plain numbers given to :class:`FurParams` become fixed values. Draws are clipped to the parameter's
    legal range.
    """

    kind: str
    a: float = 0.0
    b: float = 0.0
    map: np.ndarray | None = field(default=None, repr=False)
    source: str = ""   # surface: the map's name (a vertex group or an image), which FurGen cannot read itself

    KINDS = ("fixed", "uniform", "normal", "lognormal", "texture", "surface")

    @classmethod
    def fixed(cls, value):
        return cls("fixed", float(value))

    @classmethod
    def uniform(cls, low, high):
        return cls("uniform", float(low), float(high))

    @classmethod
    def normal(cls, mean, std):
        return cls("normal", float(mean), float(std))

    @classmethod
    def lognormal(cls, median, sigma):
        return cls("lognormal", float(median), float(sigma))

    @classmethod
    def texture(cls, image, low, high):
        """Map ``image`` (2-D, values in [0, 1]) onto [low, high], sampled at each root with wrapping bilinear filtering."""
        return cls("texture", float(low), float(high), np.asarray(image, dtype=np.float64))

    @classmethod
    def surface(cls, low, high, source=""):
        """Read over the body from a surface map named ``source`` (a map value m in [0, 1] gives
        low + (high - low) m). One strand set cannot hold it: :mod:`furgen.variants` bakes a few
        strand sets at levels of the map, each with this parameter fixed."""
        return cls("surface", float(low), float(high), source=str(source))

    def validate(self, name: str, spec: ParamSpec) -> None:
        if self.kind not in self.KINDS:
            raise ValueError(f"{name}: unknown parameter kind {self.kind!r}; allowed {', '.join(self.KINDS)}")
        for label, v in (("a", self.a), ("b", self.b)):
            if not math.isfinite(v):
                raise ValueError(f"{name}: {self.kind} argument {label}={v!r} must be finite")
        if self.kind == "fixed" and not spec.low <= self.a <= spec.high:
            raise _range_error(name, self.a, spec)
        if self.kind == "uniform" and not (spec.low <= self.a <= self.b <= spec.high):
            raise _range_error(name, (self.a, self.b), spec, " with low <= high")
        if self.kind in ("normal", "lognormal") and self.b < 0:
            raise ValueError(f"{name}: spread {self.b!r} must be >= 0")
        if self.kind == "lognormal" and self.a <= 0:
            raise ValueError(f"{name}: lognormal median {self.a!r} must be > 0")
        if self.kind == "texture":
            m = self.map
            if m is None or m.ndim != 2 or m.shape[0] < 1 or m.shape[1] < 1:
                shape = None if m is None else m.shape
                raise ValueError(f"{name}: texture map must be a 2-D array, got shape {shape}")
            if not np.isfinite(m).all():
                raise ValueError(f"{name}: texture map holds NaN or infinite values")
            if m.min() < 0 or m.max() > 1:
                raise ValueError(f"{name}: texture map values must lie in [0, 1], got {m.min():g} to {m.max():g}")
        if self.kind in ("texture", "surface"):   # Low and High, each within the parameter's range
            for v in (self.a, self.b):
                if not spec.low <= v <= spec.high:
                    raise _range_error(name, v, spec, " (Surface Map Low and High)" if self.kind == "surface" else "")

    def sample(self, spec: ParamSpec, uv: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Values for strands rooted at ``uv`` (n, 2) in tile units [0, 1)."""
        n = len(uv)
        if self.kind == "surface":
            raise ValueError(f"{spec.name} is read from the surface map {self.source!r}: a strand set holds one value; "
                             f"bake its variants (furgen.variants.variant_params)")
        if self.kind == "fixed":
            values = np.full(n, self.a)
        elif self.kind == "uniform":
            values = rng.uniform(self.a, self.b, n)
        elif self.kind == "normal":
            values = rng.normal(self.a, self.b, n)
        elif self.kind == "lognormal":
            values = self.a * np.exp(self.b * rng.standard_normal(n))
        else:
            values = self.a + (self.b - self.a) * _bilinear_wrap(self.map, uv)
        return np.clip(values, spec.low, spec.high)

    def to_json(self):
        if self.kind == "fixed":
            return self.a
        d = {"kind": self.kind, "a": self.a, "b": self.b}
        if self.kind == "texture":
            d["map"] = self.map.tolist()
        if self.kind == "surface":
            d["source"] = self.source   # the map's name, never its values
        return d

    @classmethod
    def from_json(cls, value):
        if isinstance(value, dict):
            m = value.get("map")
            return cls(value["kind"], float(value["a"]), float(value["b"]),
                       None if m is None else np.asarray(m, dtype=np.float64), str(value.get("source", "")))
        return cls.fixed(value)

    def mean_hint(self, spec: ParamSpec) -> float:
        """A representative value (for memory estimates and shader defaults)."""
        if self.kind in ("fixed", "normal"):
            v = self.a
        elif self.kind in ("uniform", "surface"):
            v = 0.5 * (self.a + self.b)
        elif self.kind == "lognormal":
            v = self.a * math.exp(0.5 * self.b * self.b)
        else:
            v = self.a + (self.b - self.a) * float(self.map.mean())
        return min(max(v, spec.low), spec.high)

    def upper_hint(self, spec: ParamSpec) -> float:
        """A value most strands stay below (for footprint sizes)."""
        if self.kind == "fixed":
            v = self.a
        elif self.kind == "uniform":
            v = self.b
        elif self.kind == "normal":
            v = self.a + 4 * self.b
        elif self.kind == "lognormal":
            v = self.a * math.exp(4 * self.b)
        else:
            v = max(self.a, self.b)
        return min(max(v, spec.low), spec.high)

    def __eq__(self, other):
        if not isinstance(other, Param):
            return NotImplemented
        same_map = (self.map is None and other.map is None) or (
            self.map is not None and other.map is not None and np.array_equal(self.map, other.map))
        return (self.kind, self.a, self.b, self.source) == (other.kind, other.a, other.b, other.source) and same_map

    __hash__ = None


def _bilinear_wrap(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Sample ``image`` at ``uv`` in [0, 1) with texel centres at (i + 0.5) / size, wrapping at the edges."""
    h, w = image.shape
    x = uv[:, 0] * w - 0.5
    y = uv[:, 1] * h - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = x - x0
    fy = y - y0
    x0 = x0.astype(np.int64) % w
    y0 = y0.astype(np.int64) % h
    x1 = (x0 + 1) % w
    y1 = (y0 + 1) % h
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


@dataclass(frozen=True)
class FurParams:
    """Every setting of a coat, validated on construction (see :data:`SPECS` for units and ranges).

    Per-strand fields accept a number (a fixed value) or a :class:`Param`.
    """

    shells: int = SPECS["shells"].default
    resolution: int = SPECS["resolution"].default
    max_height: float = SPECS["max_height"].default
    tile_size: float = SPECS["tile_size"].default
    density: float = SPECS["density"].default
    thickness_base: Param = SPECS["thickness_base"].default
    thickness_tip: Param = SPECS["thickness_tip"].default
    length: Param = SPECS["length"].default
    tilt: Param = SPECS["tilt"].default
    azimuth: Param = SPECS["azimuth"].default
    curl_radius: Param = SPECS["curl_radius"].default
    curl_turns: Param = SPECS["curl_turns"].default
    shade: Param = field(default_factory=lambda: Param.uniform(0.0, 1.0))
    color_variation: float = SPECS["color_variation"].default
    root_color: tuple = SPECS["root_color"].default
    tip_color: tuple = SPECS["tip_color"].default
    shininess: float = SPECS["shininess"].default
    lut_size: int = SPECS["lut_size"].default
    memory_limit: int = SPECS["memory_limit"].default

    def __post_init__(self):
        for name, spec in SPECS.items():
            value = getattr(self, name)
            if spec.per_strand:
                if not isinstance(value, Param):
                    value = Param.fixed(_number(name, value, spec))
                value.validate(name, spec)
            elif spec.color:
                value = _color(name, value, spec)
            else:
                value = _number(name, value, spec)
                if spec.integer:
                    if value != int(value):
                        raise ValueError(f"{name}={value!r} must be a whole number")
                    value = int(value)
            object.__setattr__(self, name, value)
        res = self.resolution
        if res & (res - 1):
            raise ValueError(f"resolution={res!r} must be a power of two from 16 to 4096")
        count = self.strand_count
        if count > 1 << 31:
            raise ValueError(f"density={self.density!r} gives {count} hairs per tile; allowed at most 2^31")

    @property
    def strand_count(self) -> int:
        return int(round(self.density * self.tile_size * self.tile_size))

    def replace(self, **changes) -> "FurParams":
        return dataclasses.replace(self, **changes)

    def to_json(self) -> dict:
        out = {}
        for name, spec in SPECS.items():
            v = getattr(self, name)
            out[name] = v.to_json() if spec.per_strand else (list(v) if spec.color else v)
        return out

    @classmethod
    def from_json(cls, data: dict) -> "FurParams":
        unknown = set(data) - set(SPECS)
        if unknown:
            raise ValueError(f"unknown parameters {sorted(unknown)}; allowed {sorted(SPECS)}")
        kw = {}
        for name, v in data.items():
            spec = SPECS[name]
            kw[name] = Param.from_json(v) if spec.per_strand else (tuple(v) if spec.color else v)
        return cls(**kw)


def _number(name, value, spec: ParamSpec) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} must be a number from {spec.low:g} to {spec.high:g} {spec.unit}") from None
    if not math.isfinite(v) or not spec.low <= v <= spec.high:
        raise _range_error(name, value, spec)
    return v


def _color(name, value, spec: ParamSpec) -> tuple:
    try:
        rgb = tuple(float(c) for c in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} must be three numbers in [0, 1]") from None
    if len(rgb) != 3 or not all(math.isfinite(c) and spec.low <= c <= spec.high for c in rgb):
        raise ValueError(f"{name}={value!r} must be three numbers in [0, 1] ({spec.unit})")
    return rgb
