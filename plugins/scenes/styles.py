"""Styles: which procedural materials and what lighting a scene of a style gets.

Every choice is drawn from the scene's seeded generator, so two seeds of one style differ in
colours, patterns and light (colour temperature, key-light direction, lamp strength) while
keeping the style's character:
- apartment: wood or tiled floors, plaster or wallpaper walls, warm light (2700-3600 K), rugs;
- office: carpet or tiles, grey-white walls, ceiling panels, cool light (4000-6500 K);
- gallery: concrete or wood floors, white walls full of paintings, neutral light (3500-5000 K).
"""

from __future__ import annotations

import colorsys

import numpy as np

from engine.artifacts import Lighting, Material

STYLES = ("apartment", "office", "gallery")


def kelvin_to_rgb(kelvin: float) -> list[float]:
    """Approximate RGB of a black body at `kelvin` (Tanner Helland's fit), max channel 1."""
    t = kelvin / 100.0
    r = 255.0 if t <= 66 else 329.698727446 * (t - 60) ** -0.1332047592
    g = 99.4708025861 * np.log(t) - 161.1195681661 if t <= 66 else 288.1221695283 * (t - 60) ** -0.0755148492
    b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5177312231 * np.log(t - 10) - 305.0447927307)
    rgb = np.clip(np.array([r, g, b]), 0, 255) / 255.0
    return (rgb / rgb.max()).tolist()


def hsv(h: float, s: float, v: float) -> list[float]:
    return list(colorsys.hsv_to_rgb(h % 1.0, float(np.clip(s, 0, 1)), float(np.clip(v, 0, 1))))


class MaterialBank:
    """The scene's material list; `add` returns the index faces refer to."""

    def __init__(self, rng):
        self.materials: list[Material] = []
        self.rng = rng

    def add(self, kind: str, base, accent=None, scale: float = 1.0, **params) -> int:
        seed = int(self.rng.integers(0, 2**31 - 1))
        accent = list(accent) if accent is not None else [float(c) * 0.6 for c in base]
        self.materials.append(Material(kind, [float(c) for c in base], [float(c) for c in accent],
                                       float(scale), seed, {k: float(v) for k, v in params.items()}))
        return len(self.materials) - 1


def wood_colors(rng):
    h = rng.uniform(0.06, 0.1)
    v = rng.uniform(0.4, 0.75)
    return hsv(h, rng.uniform(0.3, 0.55), v), hsv(h - 0.01, 0.55, v * 0.6)


def wall_material(bank: MaterialBank, style: str, label: str) -> int:
    rng = bank.rng
    if style == "gallery":
        return bank.add("plaster", hsv(rng.uniform(0.05, 0.15), rng.uniform(0.0, 0.06),
                                       rng.uniform(0.72, 0.82)), period=2.56)
    if style == "office":
        if rng.uniform() < 0.3:  # an accent wallpaper / textured panel
            base = hsv(rng.uniform(0, 1), 0.15, 0.85)
            return bank.add("wallpaper", base, hsv(rng.uniform(0, 1), 0.3, 0.55), pattern=1,
                            motif=0.3, period=2.56)
        return bank.add("plaster", hsv(rng.uniform(0.5, 0.65), rng.uniform(0.0, 0.08),
                                       rng.uniform(0.75, 0.9)), period=2.56)
    if label in ("bedroom", "study", "dining room") and rng.uniform() < 0.6:
        base = hsv(rng.uniform(0, 1), rng.uniform(0.1, 0.3), rng.uniform(0.75, 0.92))
        accent = hsv(rng.uniform(0, 1), rng.uniform(0.3, 0.6), rng.uniform(0.35, 0.6))
        return bank.add("wallpaper", base, accent, pattern=int(rng.integers(3)),
                        motif=rng.uniform(0.16, 0.3), period=2.56)
    return bank.add("plaster", hsv(rng.uniform(0.0, 1.0), rng.uniform(0.05, 0.22),
                                   rng.uniform(0.75, 0.93)), period=2.56)


def floor_material(bank: MaterialBank, style: str, label: str, shared: dict) -> int:
    rng = bank.rng
    wet = label in ("kitchen", "bathroom", "kitchenette")
    if wet:
        return bank.add("tiles", hsv(rng.uniform(0, 1), rng.uniform(0.0, 0.15), rng.uniform(0.6, 0.9)),
                        hsv(rng.uniform(0, 1), 0.1, 0.5), tile=rng.uniform(0.2, 0.45), period=4.0,
                        texel=0.008)
    if "floor" not in shared:
        if style == "office":
            shared["floor"] = bank.add("carpet", hsv(rng.uniform(0.5, 0.7), rng.uniform(0.1, 0.35),
                                                     rng.uniform(0.3, 0.55)),
                                       hsv(rng.uniform(0.5, 0.7), 0.2, 0.25), scale=rng.uniform(0.8, 1.4),
                                       period=2.56, texel=0.008)
        elif style == "gallery" and rng.uniform() < 0.6:
            shared["floor"] = bank.add("concrete", hsv(0.08, 0.03, rng.uniform(0.5, 0.7)), period=4.0,
                                       texel=0.008)
        else:
            base, accent = wood_colors(rng)
            shared["floor"] = bank.add("wood", base, accent, plank_width=rng.uniform(0.12, 0.22),
                                       plank_length=rng.uniform(1.0, 2.0), period=4.0,
                                       texel=0.008)
    return shared["floor"]


def ceiling_material(bank: MaterialBank, style: str, shared: dict) -> int:
    rng = bank.rng
    if "ceiling" not in shared:
        if style == "office":
            shared["ceiling"] = bank.add("tiles", hsv(0.1, 0.02, 0.9), hsv(0.1, 0.0, 0.6), tile=0.6,
                                         grout=0.012, period=4.0)
        else:
            shared["ceiling"] = bank.add("plaster", hsv(0.1, 0.03, rng.uniform(0.88, 0.96)), period=2.56,
                                         knock=0.07)
    return shared["ceiling"]


def lighting_for(rng, style: str, lamp_positions: list[np.ndarray]) -> Lighting:
    kelvin = {"apartment": (2700, 3600), "office": (4000, 6500), "gallery": (3500, 5000)}.get(
        style, (3000, 5500))
    color = kelvin_to_rgb(rng.uniform(*kelvin))
    azimuth, elevation = rng.uniform(0, 2 * np.pi), rng.uniform(np.radians(35), np.radians(70))
    direction = [float(np.cos(elevation) * np.cos(azimuth)), float(np.cos(elevation) * np.sin(azimuth)),
                 float(-np.sin(elevation))]
    lamp_power = rng.uniform(0.25, 0.5)
    lamp_kelvin = rng.uniform(*kelvin)
    lamp_color = kelvin_to_rgb(lamp_kelvin)
    point_lights = [[float(p[0]), float(p[1]), float(p[2]), float(lamp_power * rng.uniform(0.8, 1.2))]
                    + lamp_color for p in lamp_positions]
    return Lighting(ambient=float(rng.uniform(0.5, 0.7)), direction=direction,
                    intensity=float(rng.uniform(0.25, 0.45)), color=color, point_lights=point_lights)
