"""Procedural solid textures, baked once per material into a periodic image.

A material's texture lives on a plane chart computed from the world point and the surface normal
(both in the material's frame, see engine.scene_ops.material_frame):

- near-horizontal surfaces (|n_z| > 0.7): (s, t) = (x, y);
- other surfaces: s = position along the wall (x, y) . (-n_y, n_x) / |n_xy|, t = z, where n is the
  face's front normal (right-hand rule on its vertex order; the generator puts it towards the
  room), so a poster reads left to right from the room.

Each kind is evaluated on a regular grid of that chart over one period (`params["period"]` or
`size_s` x `size_t` metres, texel about `params["texel"]`, rounded to power-of-two sizes) and
stored; the renderer then interpolates per-face chart corners and looks the texel up. Periodic
noise makes the bake tile seamlessly. Materials with `params["repeat"] = 0` (posters, paintings,
rugs, window panes) cover exactly [s0, s0 + size_s] x [t0, t0 + size_t] and are placed by the
generator on a quad of that size.
"""

from __future__ import annotations

import numpy as np

from engine.artifacts import Material
from engine.errors import InputError

EMISSIVE_KINDS = {"window", "sky", "lamp"}
DEFAULT_TEXEL = 0.005  # metres: ~1 texel per pixel at 1.6 m for a 640 px, 60 degree camera


def chart_size(material: Material) -> tuple[float, float, float]:
    """(size_s, size_t, texel) in metres of the baked chart of a material."""
    p = material.params
    texel = float(p.get("texel", DEFAULT_TEXEL))
    period = float(p.get("period", 3.0))
    return float(p.get("size_s", period)), float(p.get("size_t", period)), texel


def bake_shape(material: Material, max_texels: int = 1_200_000) -> tuple[int, int]:
    """(width, height) in texels of a material's bake: powers of two (so wrapping is a bit mask)
    near size / texel, within `max_texels`."""
    size_s, size_t, texel = chart_size(material)
    w = 2 ** int(np.clip(np.round(np.log2(max(size_s / texel, 1.0))), 2, 12))
    h = 2 ** int(np.clip(np.round(np.log2(max(size_t / texel, 1.0))), 2, 12))
    while w * h > max_texels and max(w, h) > 4:
        if w >= h:
            w //= 2
        else:
            h //= 2
    return w, h


def bake(material: Material, max_texels: int = 1_200_000) -> np.ndarray:
    """HxWx3 float32 image of the material over one chart period (rows = t, cols = s)."""
    w, h = bake_shape(material, max_texels)
    size_s, size_t, _ = chart_size(material)
    fn = KINDS.get(material.kind)
    if fn is None:
        raise InputError(f"material kind '{material.kind}' is unknown; kinds: {', '.join(sorted(KINDS))}")
    rng = np.random.default_rng(material.seed)
    s = ((np.arange(w) + 0.5) / w * size_s).astype(np.float32)
    t = ((np.arange(h) + 0.5) / h * size_t).astype(np.float32)
    S, T = np.meshgrid(s, t)
    ctx = _Ctx(material, rng, S, T, size_s, size_t)
    img = fn(ctx)
    return np.clip(img, 0.0, 1.0).astype(np.float32)


class _Ctx:
    def __init__(self, m: Material, rng, S, T, size_s, size_t):
        self.m, self.rng, self.S, self.T = m, rng, S, T
        self.size_s, self.size_t = size_s, size_t
        self.base = np.asarray(m.base_color, np.float32)
        self.accent = np.asarray(m.accent_color, np.float32)
        self.scale = float(m.scale)

    def p(self, key, default):
        return float(self.m.params.get(key, default))

    def noise(self, cells_per_m: float, octaves: int = 4, persistence: float = 0.5) -> np.ndarray:
        """Periodic fractal noise, roughly in [-1, 1]: spectral synthesis with energy from
        `cells_per_m`/2 cycles per metre up over `octaves` octaves, amplitude falling by
        `persistence` per octave. Periodic over the chart, so bakes tile seamlessly. Band-limited
        noise is synthesised on the smallest grid that holds its band, then upsampled."""
        h, w = self.S.shape
        f0 = 0.5 * cells_per_m
        f1 = f0 * 2.0**octaves
        # grid just large enough for the band (2 samples per cycle, x2 margin), at most full size
        gh = int(min(h, 2 ** int(np.ceil(np.log2(max(8.0, 4.0 * f1 * self.size_t))))))
        gw = int(min(w, 2 ** int(np.ceil(np.log2(max(8.0, 4.0 * f1 * self.size_s))))))
        fy = np.fft.fftfreq(gh, d=self.size_t / gh)[:, None]  # cycles per metre
        fx = np.fft.rfftfreq(gw, d=self.size_s / gw)[None, :]
        f = np.sqrt(fx * fx + fy * fy)
        band = np.flatnonzero((f >= f0 * 0.7) & (f <= f1))
        if not len(band):
            return np.zeros((h, w), np.float32)
        beta = -np.log2(max(persistence, 1e-3))  # amplitude ~ f^-beta per octave
        amp = (f.ravel()[band] / f0) ** (-beta)
        spectrum = np.zeros(f.size, np.complex128)
        spectrum[band] = amp * (self.rng.standard_normal(len(band))
                                + 1j * self.rng.standard_normal(len(band)))
        small = np.fft.irfft2(spectrum.reshape(f.shape), s=(gh, gw))
        small /= 2.5 * max(float(small.std()), 1e-9)
        small = small.astype(np.float32)
        if (gh, gw) == (h, w):
            return small
        from scipy import ndimage

        return ndimage.zoom(small, (h / gh, w / gw), order=1, mode="grid-wrap", grid_mode=True)[:h, :w]

    def mix(self, a, b, t):
        t = np.asarray(t, np.float32)[..., None]
        return np.asarray(a, np.float32) * (1.0 - t) + np.asarray(b, np.float32) * t


def _fit(size: float, cell: float) -> float:
    """A cell size close to `cell` that divides `size` (keeps periodic patterns seamless)."""
    return size / max(1, round(size / cell))


# -- kinds ------------------------------------------------------------------------------------------


def plaster(c: _Ctx) -> np.ndarray:
    """Knock-down plaster: soft low-frequency shading plus flattened blobs of trowelled plaster
    (the finish of many real walls), fine speckle and faint stains."""
    n = c.noise(4.0 * c.scale, octaves=5, persistence=0.7)
    blobs = c.noise(9.0 * c.scale, octaves=3, persistence=0.55)
    knock = np.clip((blobs - 0.05) * 5.0, 0.0, 1.0)
    knock += 0.6 * np.clip((c.noise(22.0 * c.scale, octaves=2) - 0.15) * 5.0, 0.0, 1.0)
    pores = np.clip((c.noise(45.0, octaves=1) - 0.45) * 4.0, 0.0, 1.0)
    speck = c.noise(90.0, octaves=1)
    stain = np.clip(c.noise(0.8, octaves=2), 0, 1)
    k = c.p("knock", 0.18)  # relief strength: smooth ceilings use less
    shade = 1.0 + 0.06 * n + k * knock - 0.55 * k * pores + 0.04 * speck - 0.04 * stain
    return c.base * shade[..., None]


def wallpaper(c: _Ctx) -> np.ndarray:
    cell = _fit(c.size_s, c.p("motif", 0.22) * c.scale)
    u = c.S / cell
    v = c.T / _fit(c.size_t, cell)
    pattern = int(c.p("pattern", 0)) % 3
    fu, fv = u - np.floor(u) - 0.5, v - np.floor(v) - 0.5
    if pattern == 0:  # damask-like diamonds with a dot in each
        d = np.abs(fu) + np.abs(fv)
        motif = (np.abs(d - 0.32) < 0.06) | (np.hypot(fu, fv) < 0.09)
    elif pattern == 1:  # stripes with small flowers between
        stripe = np.abs(fu) < 0.08
        petal = np.hypot(fu - 0.0, fv) * (1 + 0.5 * np.cos(5 * np.arctan2(fv, fu)))
        motif = stripe | ((petal < 0.18) & (np.abs(fu) > 0.12))
    else:  # offset circles
        fu2 = (u + 0.5 * (np.floor(v) % 2)) % 1.0 - 0.5
        r = np.hypot(fu2, fv)
        motif = (np.abs(r - 0.28) < 0.05) | (r < 0.07)
    grain = 1.0 + 0.12 * c.noise(12.0, octaves=4) + 0.06 * c.noise(70.0, octaves=1)
    fine_u, fine_v = (u * 3.0) % 1.0 - 0.5, (v * 3.0) % 1.0 - 0.5  # a small secondary print
    fine = (np.hypot(fine_u, fine_v) < 0.12).astype(np.float32) * 0.35
    img = c.mix(c.base, c.accent, np.maximum(motif.astype(np.float32) * 0.85, fine)) * grain[..., None]
    seam = _fit(c.size_s, 0.53)
    img *= (1.0 - 0.15 * (np.abs((c.S / seam) % 1.0 - 0.5) > 0.497))[..., None]
    return img


def wood(c: _Ctx) -> np.ndarray:
    width = _fit(c.size_t, c.p("plank_width", 0.16) * c.scale)
    length = _fit(c.size_s, c.p("plank_length", 1.5) * c.scale)
    row = np.floor(c.T / width)
    offset = (row * 0.37 % 1.0) * length
    col = np.floor((c.S + offset) / length)
    key = (row * 131 + col * 17) % 997
    tint = (np.sin(key * 12.9898) * 43758.5453) % 1.0  # per-plank variation
    warp = c.noise(1.5, octaves=4)
    grain = np.sin((c.T * 90.0 + warp * 6.0 + key) * 2.0) * 0.5 + 0.5
    fine = c.noise(25.0, octaves=3)
    img = c.mix(c.base, c.accent, 0.25 + 0.5 * tint) * (0.85 + 0.2 * grain + 0.08 * fine)[..., None]
    gap_t = np.minimum(c.T % width, width - c.T % width) < 0.0025
    gap_s = np.minimum((c.S + offset) % length, length - (c.S + offset) % length) < 0.0025
    img[gap_t | gap_s] *= 0.35
    # knots
    knots = np.clip(c.noise(6.0, octaves=2) - 0.7, 0, 1) * 3.0
    return img * (1.0 - 0.3 * np.clip(knots, 0, 1))[..., None]


def tiles(c: _Ctx) -> np.ndarray:
    size = _fit(c.size_s, c.p("tile", 0.4) * c.scale)
    size_t = _fit(c.size_t, size)
    grout = c.p("grout", 0.005)
    i, j = np.floor(c.S / size), np.floor(c.T / size_t)
    key = (i * 7 + j * 131) % 1009
    tint = (np.sin(key * 78.233) * 43758.5453) % 1.0
    vein = np.abs(c.noise(2.5, octaves=5))
    img = c.mix(c.base, c.accent, 0.15 * tint + 0.6 * np.clip(1.0 - vein * 6.0, 0, 1))
    img *= (0.93 + 0.1 * c.noise(30.0, octaves=2))[..., None]
    edge = np.minimum(np.minimum(c.S % size, size - c.S % size),
                      np.minimum(c.T % size_t, size_t - c.T % size_t))
    img[edge < grout] = np.float32(0.55) * c.accent * 0.6 + 0.25
    return img


def carpet(c: _Ctx) -> np.ndarray:
    fine = c.noise(80.0, octaves=2)
    blotch = c.noise(2.0, octaves=3)
    cell = _fit(c.size_s, 0.5 * c.scale)
    check = ((np.floor(c.S / cell) + np.floor(c.T / _fit(c.size_t, cell))) % 2).astype(np.float32)
    img = c.mix(c.base, c.accent, 0.25 * check + 0.2 * (blotch > 0.3))
    return img * (0.9 + 0.2 * fine)[..., None]


def concrete(c: _Ctx) -> np.ndarray:
    n = c.noise(2.0, octaves=6, persistence=0.65)
    speck = (c.noise(70.0, octaves=1) > 0.6).astype(np.float32)
    joint = _fit(c.size_s, 1.5)
    lines = (np.minimum(c.S % joint, joint - c.S % joint) < 0.003) | \
            (np.minimum(c.T % _fit(c.size_t, 1.5), _fit(c.size_t, 1.5) - c.T % _fit(c.size_t, 1.5)) < 0.003)
    img = c.base * (1.0 + 0.25 * n - 0.15 * speck)[..., None]
    img[lines] *= 0.6
    return img


def fabric(c: _Ctx) -> np.ndarray:
    weave = np.sin(c.S * 900.0) * np.sin(c.T * 900.0)
    n = c.noise(6.0, octaves=4)
    stripe = (np.floor(c.T / _fit(c.size_t, 0.12 * c.scale)) % 2).astype(np.float32)
    img = c.mix(c.base, c.accent, 0.3 * stripe * c.p("striped", 1.0))
    return img * (0.88 + 0.06 * weave + 0.18 * n)[..., None]


def painted(c: _Ctx) -> np.ndarray:
    """Painted or laminated furniture: flat colour, fine noise, grain streaks."""
    n = c.noise(8.0, octaves=5)
    streak = np.sin(c.S * 40.0 + c.noise(2.0, octaves=2) * 8.0)
    return c.base * (0.9 + 0.15 * n + 0.05 * streak)[..., None]


def poster(c: _Ctx) -> np.ndarray:
    """An abstract picture in a dark frame: gradient ground, blobs, bars, circles, text lines."""
    u, v = c.S / c.size_s, c.T / c.size_t  # 0..1 over the poster
    rng = c.rng
    palette = np.clip(rng.uniform(0.05, 1.0, (6, 3)) * np.array([1.0, 0.9, 0.9]), 0, 1).astype(np.float32)
    palette[0] = c.base
    palette[1] = c.accent
    img = c.mix(palette[0], palette[1], v * 0.8 + 0.2 * u)
    for _ in range(int(rng.integers(4, 9))):
        col = palette[rng.integers(2, 6)]
        kind = rng.integers(0, 3)
        cu, cv = rng.uniform(0.1, 0.9, 2)
        if kind == 0:
            r = rng.uniform(0.05, 0.25)
            sel = np.hypot((u - cu) * c.size_s, (v - cv) * c.size_t) < r * min(c.size_s, c.size_t) * 2
        elif kind == 1:
            hw, hh = rng.uniform(0.05, 0.35, 2)
            sel = (np.abs(u - cu) < hw) & (np.abs(v - cv) < hh)
        else:
            ang = rng.uniform(0, np.pi)
            d = (u - cu) * np.cos(ang) + (v - cv) * np.sin(ang)
            sel = np.abs(d) < rng.uniform(0.01, 0.05)
        img[sel] = col
    img *= (0.92 + 0.12 * c.noise(20.0, octaves=3))[..., None]
    # a few "text" lines near the bottom
    lines = (v < 0.22) & (v > 0.06) & (np.abs((v * 30) % 1.0 - 0.5) < 0.2) & (u > 0.12) & (u < 0.88)
    word = c.noise(30.0, octaves=1) > -0.1
    img[lines & word] = 0.08
    frame = c.p("frame", 0.03)
    border = (c.S < frame) | (c.S > c.size_s - frame) | (c.T < frame) | (c.T > c.size_t - frame)
    img[border] = np.float32(0.12) * (0.8 + 0.4 * c.accent)
    return img


def rug(c: _Ctx) -> np.ndarray:
    u, v = c.S / c.size_s, c.T / c.size_t
    d = np.minimum(np.minimum(u, 1 - u) * c.size_s, np.minimum(v, 1 - v) * c.size_t)
    band = ((d * 12.0 / c.scale) % 1.0 < 0.4) & (d < 0.3)
    du, dv = np.abs(u - 0.5) * c.size_s, np.abs(v - 0.5) * c.size_t
    diamond = ((du + dv) * 8.0 % 1.0) < 0.35
    img = c.mix(c.base, c.accent, np.where(d < 0.3, band, diamond * 0.7).astype(np.float32))
    fringe = d < 0.02
    img[fringe] = 0.85
    return img * (0.85 + 0.2 * c.noise(60.0, octaves=2))[..., None]


def sky(c: _Ctx) -> np.ndarray:
    """What a window shows: bright sky with clouds over a far skyline, with mullions."""
    h = c.T / max(c.size_t, 1e-6)
    sky_col = c.mix(np.array([0.92, 0.95, 1.0]), c.base, np.clip(h, 0, 1))
    clouds = np.clip(c.noise(1.5, octaves=5) * 1.8, 0, 1)
    img = c.mix(sky_col, np.array([1.0, 1.0, 1.0]), clouds * 0.8)
    skyline = h < 0.25 + 0.1 * (np.floor(c.S * 3.0) * 0.618 % 1.0)
    img[skyline] = (0.55 * c.accent + 0.2) * (0.9 + 0.1 * c.noise(10.0, octaves=2)[skyline, None])
    bar = c.p("mullion", 0.035)
    u = c.S % _fit(c.size_s, c.p("pane", 0.6))
    pane = _fit(c.size_s, c.p("pane", 0.6))
    frame = (np.minimum(u, pane - u) < bar / 2) | (np.abs(h - 0.55) < bar / (2 * c.size_t)) | \
            (c.T < bar) | (c.T > c.size_t - bar)
    img[frame] = 0.93
    return img


def plain(c: _Ctx) -> np.ndarray:
    return c.base * (1.0 + 0.05 * c.noise(10.0, octaves=3))[..., None]


KINDS = {
    "plaster": plaster, "wallpaper": wallpaper, "wood": wood, "tiles": tiles, "carpet": carpet,
    "concrete": concrete, "fabric": fabric, "painted": painted, "poster": poster, "painting": poster,
    "rug": rug, "window": sky, "sky": sky, "plain": plain, "lamp": plain,
}
