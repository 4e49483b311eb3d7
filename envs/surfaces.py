"""Floor surfaces as MuJoCo contact presets, and rough outdoor terrains as heightfields.

A surface sets the foot-floor contact of one world: sliding friction, stiffness and damping (MuJoCo ``solref``),
and impedance (``solimp``). The floor is one shape shared by every world (Newton world -1), so the simulator writes
these parameters on each world's *foot* spheres. The feet have geom priority 1 over the floor's 0, so MuJoCo takes
the foot's friction and solimp; for ``solref`` it takes the element-wise minimum of the two geoms when either is in
direct (negative) form, and a direct foot value is always below the floor's positive default, so the foot wins there
too (``mujoco_warp._src.collision_core.contact_material_params``).

Stiffness model (indoor floors; † marks an estimate, not a measurement):

* A floor spring ``k`` [N/m] per foot and a damping ratio ``zeta`` become the MuJoCo direct form
  ``solref = (-k/m, -2 zeta sqrt(k/m))``, with ``m`` the mass one foot carries in double support (half the world's
  mass, shoes included). MuJoCo's direct form is acceleration-level: every contact row of a foot asks for the same
  reference acceleration, so a foot on K spheres acts as one spring k (no division by K).
* Soft layers: ``k = E A / h`` over ``A`` = 75 cm², half the G1's 0.208 m x 0.076 m foot plate (the heel or ball
  half loaded at touchdown†). E and h are those of ``quietwalk_warp.acoustics.materials`` (carpet pile 0.3 MPa, 8 mm;
  yoga-mat foam 0.5 MPa, 6 mm; reference ranges 0.1-1 MPa†, 5-10 / 3-15 mm). So on this material data the yoga mat
  is *stiffer* than the carpet (6.3e5 vs 2.8e5 N/m): the order is concrete > wood > yoga_mat > carpet.
* Hard floors are stiffer than a 500 Hz step can resolve (concrete indentation 2 E* a ~ 4e9 N/m, the G1's rubber
  pad ~1e8 N/m). ``concrete`` is therefore the stiffest contact the step resolves well: k = 1.5e6 N/m, i.e.
  omega = sqrt(k/m) ~ 300 rad/s, omega * dt ~ 0.6 at dt = 2 ms. ``wood`` is a boarded joist floor: about 1 mm
  deflection per kN† -> 1.0e6 N/m, in series with the across-grain indentation (~1.5e8 N/m, negligible).
* The damping ratio is the foot-floor contact's, dominated by the robot side (rubber pad, leg): near critical, like
  MuJoCo's default dampratio 1. Hard floors get 0.7, the lowest at which a PD-held G1 stands without contact chatter
  at dt = 2 ms (measured: at 0.2-0.5 the vertical GRF rattles by ~10 % of m g; carpet needs >= 0.5); the soft layers
  get more, for their foam/pile losses (loss factor 0.3-0.4) and crushing: carpet 0.9, yoga mat 1.0. Structural
  ringing of a wood floor is acoustics (``quietwalk_warp.acoustics``), not contact mechanics at 500 Hz.
* Friction (rubber sole on the floor, dry†): concrete 0.8, wood 0.6, carpet 0.7, yoga mat 1.0.
* MuJoCo's soft contact is not a pure spring: with impedance d (solimp, 0.9-0.95 here) a resting contact sinks
  only about (1 - d) / d^2 of the static m g / k of a real spring, and at these stiffnesses the sink (a few µm) is
  set by the regularisation and solver convergence rather than by k (measured, standing G1: flat 0.12 mm, the four
  floors 6-35 µm, not in stiffness order). Impacts do see the spring: a 2 cm drop of the PD-held barefoot G1 peaks
  at Σ GRF / m g = 7.9 (concrete), 7.4 (wood), 7.1 (yoga_mat), 5.6 (carpet), 3.2 (flat) (2-core CPU).
* ``flat`` is the simulator default the paper's runs use: MuJoCo's solref (0.02 s, 1.0) (omega = 50 rad/s, much
  softer than any real floor) and the menagerie foot friction 0.6.

Terrains (``TERRAINS``) are seeded heightfields with an outdoor contact preset (grass soft; gravel, stone,
asphalt). MuJoCo Warp shares one heightfield among all worlds, so several terrains in one env are tiles of one field
(:func:`terrain_grid`): rectangular strips ``size`` long along x (the direction the evaluation walks) and ``width``
wide along y (default: square), tile k centred at (0, k * pitch), pitch = ``width`` rounded to whole grid cells, so
tiles run along y, across the walk. Every tile uses the finest ``cell`` of the named terrains; a coarser preset is
generated directly at that spacing (its generator's lengths are in metres, so its statistics keep to the preset).
A tile's worlds spawn at ``spawn_x`` along its centre line (default 0: the centre), and each tile is shifted so
that the highest point within :data:`SPAWN_RADIUS` of its spawn is at z = 0; the grid row two tiles share is the
mean of both edges (a one-cell ramp in place of a step). One square terrain with its spawn at 0 is one tile centred
at the origin. A robot that leaves its tile across x (or the outer y edges) falls off the field (its episode ends);
across a seam it walks onto the next tile's relief, still with its own terrain's contact preset (contact parameters
belong to the feet). Cost: tiles x (size / cell) x (width / cell) cells (:func:`terrain_grid_shape`); Newton's
``finalize`` meshes the field and needs about 0.5 GB of host memory per million cells (1 cm gravel or cobblestone:
a 10 m square -> 1 M cells; the five terrains as 10 m squares, all at 1 cm -> 5 M cells, 2.5 GB; as the terrain
protocol's 12 m x 3 m strips -> 1.8 M cells, 0.9 GB).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SOLIMP_DEFAULT = (0.9, 0.95, 0.001, 0.5, 2.0)
"""MuJoCo's default impedance (dmin, dmax, width [m], midpoint, power)."""
LOADED_PATCH_AREA = 75e-4
"""[m^2] patch a soft layer is loaded over: half the G1 foot plate (est.)."""
MIN_DAMPING_RATIO = 0.7
"""Floor on the damping ratio of a spring contact: below it a PD-held G1 chatters at dt = 2 ms (measured). It lifts
the sole estimates of ``assets.footwear.SOLE_CONTACT_ESTIMATES`` (zeta 0.3 for a 2 kg heel-strike mass, ~0.1 for
the half-robot load mass used here)."""


@dataclass(frozen=True)
class SurfacePreset:
    """Foot-floor contact of one world.

    Attributes:
        name: preset name.
        friction: sliding friction coefficient mu [-] (MuJoCo geom friction[0]).
        stiffness: floor spring per foot [N/m]; None: use ``solref`` (MuJoCo time-constant form) as is.
        damping_ratio: zeta [-] of the floor spring (ignored when ``stiffness`` is None).
        solref: MuJoCo (timeconst [s], dampratio) when ``stiffness`` is None.
        solimp: MuJoCo impedance (dmin, dmax, width [m], midpoint, power).
        source: where the numbers come from († = estimate).
    """

    name: str
    friction: float
    stiffness: float | None = None
    damping_ratio: float = 1.0
    solref: tuple[float, float] = (0.02, 1.0)
    solimp: tuple[float, float, float, float, float] = SOLIMP_DEFAULT
    source: str = ""

    def __post_init__(self):
        if not (math.isfinite(self.friction) and self.friction > 0):
            raise ValueError(f"SurfacePreset({self.name}).friction: must be > 0, got {self.friction}")
        if self.stiffness is not None and not (math.isfinite(self.stiffness) and self.stiffness > 0):
            raise ValueError(f"SurfacePreset({self.name}).stiffness: must be > 0 [N/m] or None, got {self.stiffness}")
        if not (math.isfinite(self.damping_ratio) and self.damping_ratio >= 0):
            raise ValueError(f"SurfacePreset({self.name}).damping_ratio: must be >= 0, got {self.damping_ratio}")
        if len(self.solref) != 2 or not all(v > 0 for v in self.solref):
            raise ValueError(f"SurfacePreset({self.name}).solref: expected (timeconst > 0, dampratio > 0)")
        d0, d1, width, mid, power = self.solimp
        if not (0 < d0 <= d1 < 1 and width > 0 and 0 < mid < 1 and power >= 1):
            raise ValueError(f"SurfacePreset({self.name}).solimp: expected 0 < dmin <= dmax < 1, width > 0, "
                             f"0 < mid < 1, power >= 1; got {self.solimp}")  # fmt: skip

    def spring(self, load_mass: float) -> tuple[float, float] | None:
        """(k [N/m], c [N s/m]) per foot for a foot carrying ``load_mass`` [kg], or None (time-constant form)."""
        if self.stiffness is None:
            return None
        return self.stiffness, 2.0 * self.damping_ratio * math.sqrt(self.stiffness * load_mass)


def spring_solref(k: float, c: float, load_mass: float) -> tuple[float, float]:
    """MuJoCo direct solref (-k/m, -c/m) for a foot spring k [N/m], damper c [N s/m] carrying ``load_mass`` [kg]."""
    return -k / load_mass, -max(c, 1e-6) / load_mass


def series_spring(k1: float, c1: float, k2: float, c2: float, load_mass: float) -> tuple[float, float]:
    """Two Kelvin-Voigt elements (floor, sole) in series, as one (k, c) [N/m, N s/m] at the pair's natural frequency
    sqrt(k_series / load_mass)."""
    k_series = k1 * k2 / (k1 + k2)
    omega = math.sqrt(k_series / load_mass)
    z = 1.0 / (1.0 / complex(k1, omega * c1) + 1.0 / complex(k2, omega * c2))
    return z.real, max(z.imag, 0.0) / omega


def contact_solref(
    surface: SurfacePreset, load_mass: float, sole: tuple[float, float] | None = None
) -> tuple[float, float]:
    """The solref a world's foot spheres get: the surface, optionally in series with a compliant sole (k, c).

    Args:
        surface: the floor preset.
        load_mass: mass one foot carries [kg] (half the world's mass).
        sole: optional sole spring (stiffness [N/m], damping [N s/m]); a ``flat`` (time-constant) floor then counts
            as rigid and the sole alone sets the contact.

    Spring contacts get at least :data:`MIN_DAMPING_RATIO`.
    """
    spring = surface.spring(load_mass)
    if sole is None:
        if spring is None:
            return surface.solref
    else:
        spring = sole if spring is None else series_spring(*spring, *sole, load_mass)
    k, c = spring
    return spring_solref(k, max(c, 2.0 * MIN_DAMPING_RATIO * math.sqrt(k * load_mass)), load_mass)


def natural_frequency(solref: tuple[float, float]) -> float:
    """[rad/s] undamped natural frequency of a MuJoCo solref (either form, at impedance d = dmax)."""
    if solref[0] < 0:
        return math.sqrt(-solref[0])
    return 1.0 / (solref[0] * solref[1])


SURFACES: dict[str, SurfacePreset] = {
    "flat": SurfacePreset("flat", friction=0.6, source="MuJoCo default solref/solimp, menagerie G1 foot friction"),
    "concrete": SurfacePreset(
        "concrete", friction=0.8, stiffness=1.5e6, damping_ratio=0.7,
        source="rigid slab (2 E* a ~ 4e9 N/m): the stiffest contact a 2 ms step resolves (omega dt ~ 0.6); "
        "mu 0.8† (rubber on concrete 0.6-0.85)",
    ),
    "wood": SurfacePreset(
        "wood", friction=0.6, stiffness=1.0e6, damping_ratio=0.7,
        source="boarded joist floor ~1 mm/kN†; mu 0.6† (finished hardwood)",
    ),
    "yoga_mat": SurfacePreset(
        "yoga_mat", friction=1.0, stiffness=0.5e6 * LOADED_PATCH_AREA / 0.006, damping_ratio=1.0,
        source="foam E 0.5 MPa, 6 mm (acoustics.materials; 0.1-1 MPa†, 3-15 mm) over 75 cm²†; "
        "zeta 1.0† (eta 0.4); mu 1.0† (PVC/TPE)",
    ),
    "carpet": SurfacePreset(
        "carpet", friction=0.7, stiffness=0.3e6 * LOADED_PATCH_AREA / 0.008, damping_ratio=0.9,
        source="pile E 0.3 MPa, 8 mm (acoustics.materials; 0.1-1 MPa†, 5-10 mm) over 75 cm²†; "
        "zeta 0.9† (eta 0.3); mu 0.7† (loop pile)",
    ),
    # outdoor contact presets (the terrains' floors; usable on flat ground too)
    "grass": SurfacePreset(
        "grass", friction=0.45, stiffness=0.2e6 * LOADED_PATCH_AREA / 0.015, damping_ratio=1.0,
        source="turf: thatch/root layer E 0.2 MPa†, 15 mm† over 75 cm²; zeta 1.0†; "
        "mu 0.45† (dry 0.5-0.6, wet 0.3)",
    ),
    "gravel": SurfacePreset(
        "gravel", friction=0.6, stiffness=3.0e5, damping_ratio=1.0,
        source="loose gravel bed: grains rearrange under the foot, k 3e5 N/m†, zeta 1.0† (dissipative), mu 0.6†",
    ),
    "stone": SurfacePreset(
        "stone", friction=0.7, stiffness=1.5e6, damping_ratio=0.7,
        source="granite setts / slabs: rigid, as concrete; mu 0.7† (dry stone)",
    ),
    "asphalt": SurfacePreset(
        "asphalt", friction=0.8, stiffness=1.5e6, damping_ratio=0.7,
        source="asphalt E 1-10 GPa†: rigid at 500 Hz, as concrete; mu 0.8† (rubber on dry asphalt 0.7-0.9)",
    ),
}  # fmt: skip
"""Contact presets by name; the paper's floors are concrete, carpet, wood and yoga_mat."""


def get_surface(name: str) -> SurfacePreset:
    """A surface preset by name; unknown names list the known ones."""
    if name not in SURFACES:
        raise ValueError(f"unknown surface {name!r}; known: {sorted(SURFACES)}")
    return SURFACES[name]


# ------------------------------------------------------------------------------------------------------ terrains
@dataclass(frozen=True)
class TerrainPreset:
    """A rough outdoor terrain: a seeded heightfield and its contact preset.

    Attributes:
        name: preset name.
        kind: generator (``undulating``, ``gravel``, ``cobblestone``, ``slabs``, ``asphalt``).
        amplitude: height scale [m] (see each generator).
        wavelength: horizontal scale [m] (undulation wavelength, grain size, stone or slab pitch).
        cell: heightfield grid spacing [m].
        surface: contact preset name in :data:`SURFACES`.
        source: where the numbers come from († = estimate).
    """

    name: str
    kind: str
    amplitude: float
    wavelength: float
    cell: float
    surface: str
    source: str = ""


TERRAINS: dict[str, TerrainPreset] = {
    "grass": TerrainPreset("grass", "undulating", amplitude=0.015, wavelength=1.5, cell=0.04, surface="grass",
                           source="lawn: +-1.5 cm over 1.5 m, 3 mm tufts†"),
    "gravel": TerrainPreset("gravel", "gravel", amplitude=0.008, wavelength=0.03, cell=0.01, surface="gravel",
                            source="20-40 mm grains: 8 mm rms relief, 3 cm correlation†"),
    "cobblestone": TerrainPreset("cobblestone", "cobblestone", amplitude=0.012, wavelength=0.12, cell=0.01,
                                 surface="stone", source="10 cm setts on a 12 cm pitch, 12 mm domes, open joints†"),
    "stone_slab": TerrainPreset("stone_slab", "slabs", amplitude=0.003, wavelength=0.6, cell=0.02, surface="stone",
                                source="60 cm slabs, +-3 mm lips, 2 cm joints 3 mm deep†"),
    "asphalt": TerrainPreset("asphalt", "asphalt", amplitude=0.0015, wavelength=0.04, cell=0.02, surface="asphalt",
                             source="texture 1.5 mm rms at 4 cm, 5 mm undulation over 3 m†"),
}  # fmt: skip
"""Outdoor terrains of the paper's robustness tests (grass, gravel, cobblestone, stone slab, asphalt)."""

SPAWN_RADIUS = 0.35
"""[m] disc around a tile's spawn whose highest point the tile is shifted to z = 0 (its robots start there); a
spawn keeps at least this much to the tile's x edges (:func:`check_strip`)."""


def get_terrain(name: str) -> TerrainPreset:
    """A terrain preset by name; unknown names list the known ones."""
    if name not in TERRAINS:
        raise ValueError(f"unknown terrain {name!r}; known: {sorted(TERRAINS)}")
    return TERRAINS[name]


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], corr_cells: float) -> np.ndarray:
    """Zero-mean, unit-rms Gaussian noise with a Gaussian correlation of ``corr_cells`` grid cells (FFT filter)."""
    white = rng.standard_normal(shape)
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.rfftfreq(shape[1])[None, :]
    filt = np.exp(-2.0 * (math.pi * corr_cells) ** 2 * (fx**2 + fy**2))
    out = np.fft.irfft2(np.fft.rfft2(white) * filt, s=shape)
    out -= out.mean()
    return out / max(out.std(), 1e-12)


def check_strip(size: float, width: float | None = None, spawn_x: float = 0.0) -> None:
    """A tile ``size`` m along x, ``width`` m along y (None: square), spawning at ``spawn_x`` [m] from its centre,
    else ValueError naming the ``G1EnvConfig`` field: both sides finite and >= 1 m, the spawn disc inside the tile
    along x (|spawn_x| <= size / 2 - :data:`SPAWN_RADIUS`)."""
    for field, v in (("terrain_size", size), ("terrain_width", size if width is None else width)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 1.0:
            raise ValueError(f"{field}: must be a finite number >= 1 m, got {v!r}")
    reach = 0.5 * size - SPAWN_RADIUS
    if isinstance(spawn_x, bool) or not isinstance(spawn_x, (int, float)) or not abs(spawn_x) <= reach:
        raise ValueError(f"terrain_spawn_x: must lie within +-{reach:g} m of the tile centre (terrain_size / 2 - "
                         f"SPAWN_RADIUS {SPAWN_RADIUS} m), got {spawn_x!r}")  # fmt: skip


def tile_names(names) -> tuple[str, ...]:
    """The tiles of a terrain field: a name, or the distinct names of a sequence in first-appearance order."""
    return (names,) if isinstance(names, str) else tuple(dict.fromkeys(names))


def terrain_grid_shape(names, size: float, width: float | None = None) -> tuple[int, int]:
    """(nrow, ncol) of :func:`terrain_grid`'s field for these names, without generating it (memory: cells x ~500 B
    on the host at Newton's ``finalize``)."""
    names = tile_names(names)
    cell = min(get_terrain(name).cell for name in names)
    ncol = int(round(size / cell)) + 1
    nrow = ncol if width is None else int(round(width / cell)) + 1
    return (nrow - 1) * len(names) + 1, ncol


def terrain_heights(name: str, size: float, seed: int = 0, cell: float | None = None, *, width: float | None = None,
                    spawn_x: float = 0.0) -> tuple[np.ndarray, tuple[float, float]]:  # fmt: skip
    """Elevations of a terrain over a ``size`` (x) by ``width`` (y) m rectangle centred at the origin.

    Args:
        cell: grid spacing [m]; None: the preset's. A finer one samples the same relief (lengths are in metres).
        width: [m] along y; None: ``size`` (a square: the same field as a square of that side).
        spawn_x: [m] x of the spawn (:func:`check_strip` bounds it).

    Returns:
        heights: (ny, nx) float32 [m], row index along y, column along x (MuJoCo/Newton convention), shifted so that
            the highest point within :data:`SPAWN_RADIUS` of (``spawn_x``, 0) is at z = 0.
        half_extent: (hx, hy) [m] the field spans [-hx, hx] in x and [-hy, hy] in y.
    """
    t = get_terrain(name)
    check_strip(size, width, spawn_x)
    width = size if width is None else float(width)
    cell = t.cell if cell is None else float(cell)
    if not (math.isfinite(cell) and 0 < cell <= 0.1 * min(size, width)):
        raise ValueError(f"cell: must lie in (0, min(terrain_size, terrain_width) / 10] m, got {cell}")
    nx, ny = int(round(size / cell)) + 1, int(round(width / cell)) + 1
    hx, hy = 0.5 * (nx - 1) * cell, 0.5 * (ny - 1) * cell
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(-hx, hx, nx), np.linspace(-hy, hy, ny))  # x varies along columns
    if t.kind == "undulating":
        h = np.zeros((ny, nx))
        for _ in range(4):  # a few random plane waves around the wavelength
            ang, lam, phase = rng.uniform(0, math.pi), t.wavelength * rng.uniform(0.7, 1.4), rng.uniform(0, 2 * math.pi)
            h += np.sin(2 * math.pi * (x * math.cos(ang) + y * math.sin(ang)) / lam + phase)
        h *= t.amplitude / max(np.abs(h).max(), 1e-12)
        h += 0.003 * _smooth_noise(rng, (ny, nx), t.cell / cell)  # tufts, correlated over the preset's cell
    elif t.kind == "gravel":
        h = t.amplitude * _smooth_noise(rng, (ny, nx), t.wavelength / cell / 2.0)
    elif t.kind == "cobblestone":
        pitch, stone = t.wavelength, t.wavelength - 0.02
        row = np.floor(y / pitch)
        xo = x + 0.5 * pitch * (row % 2)  # running bond
        col = np.floor(xo / pitch)
        u, v = xo - (col + 0.5) * pitch, y - (row + 0.5) * pitch
        r2 = (u**2 + v**2) / (0.5 * stone) ** 2
        offset = rng.uniform(-0.003, 0.003, size=(4096,))[((row * 131 + col * 17) % 4096).astype(int)]
        inside = (np.abs(u) < 0.5 * stone) & (np.abs(v) < 0.5 * stone)
        h = np.where(inside, t.amplitude * np.sqrt(np.clip(1.0 - 0.5 * r2, 0.0, 1.0)) + offset, 0.0)
    elif t.kind == "slabs":
        pitch = t.wavelength
        row, col = np.floor(y / pitch), np.floor(x / pitch)
        offset = rng.uniform(-t.amplitude, t.amplitude, size=(4096,))[((row * 131 + col * 17) % 4096).astype(int)]

        def band(v):  # joints one preset cell wide: the half-open band [-cell/2, cell/2) about each joint line,
            d = v - np.round(v / pitch) * pitch  # so a finer grid puts as many of its lines in it as the width holds
            return (d >= -0.5 * t.cell - 1e-9) & (d < 0.5 * t.cell - 1e-9)

        joint = band(x) | band(y)
        h = np.where(joint, -t.amplitude - 0.003, offset)
    elif t.kind == "asphalt":
        h = t.amplitude * _smooth_noise(rng, (ny, nx), t.wavelength / cell / 2.0)
        ang = rng.uniform(0, math.pi)
        h += 0.005 * np.sin(2 * math.pi * (x * math.cos(ang) + y * math.sin(ang)) / 3.0 + rng.uniform(0, 6.3))
    else:  # pragma: no cover - presets are fixed
        raise ValueError(f"terrain {name!r}: unknown kind {t.kind!r}")
    h -= h[(x - spawn_x) ** 2 + y**2 <= SPAWN_RADIUS**2].max()
    return h.astype(np.float32), (float(hx), float(hy))


@dataclass(frozen=True)
class TerrainGrid:
    """Terrain tiles laid out as one heightfield (:func:`terrain_grid`).

    Attributes:
        names: (K,) the tiles' terrain names, tile k centred at ``tile_origins[k]``.
        heights: (nrow, ncol) float32 [m], row index along y, column along x; z = 0 at each tile's spawn.
        cell: [m] grid spacing of every tile (the finest preset ``cell`` among ``names``).
        half_extent: (hx, hy) [m] the field spans centre +- half_extent.
        center: (x, y) [m] world position of the field's centre.
        tile_origins: (K, 2) float32 [m] each tile's centre in the world.
        spawns: (K, 2) float32 [m] each tile's spawn in the world (its worlds' reset xy): centre + (spawn_x, 0).
    """

    names: tuple[str, ...]
    heights: np.ndarray
    cell: float
    half_extent: tuple[float, float]
    center: tuple[float, float]
    tile_origins: np.ndarray
    spawns: np.ndarray


def terrain_grid(names, size: float, seed: int = 0, width: float | None = None, spawn_x: float = 0.0) -> TerrainGrid:
    """One heightfield of ``size`` (x) by ``width`` (y; None: square) m tiles, one per distinct name in ``names``
    (first-appearance order), tile k centred at (0, k * pitch) with pitch = ``width`` rounded to whole cells, its
    spawn ``spawn_x`` along x from its centre (the module docstring has the layout). Every tile is
    :func:`terrain_heights` (same ``seed``, ``width``, ``spawn_x``) at the finest preset cell of ``names``, so a
    one-name grid is exactly ``terrain_heights(name, size, seed, width=width, spawn_x=spawn_x)`` at the origin."""
    names = tile_names(names)
    if not names:
        raise ValueError("terrain: expected a non-empty tuple of names, got ()")
    cell = min(get_terrain(name).cell for name in names)
    tiles = [terrain_heights(name, size, seed, cell, width=width, spawn_x=spawn_x)[0] for name in names]
    m = tiles[0].shape[0]
    heights = np.empty(terrain_grid_shape(names, size, width), dtype=np.float32)
    for k, tile in enumerate(tiles):
        heights[k * (m - 1) : k * (m - 1) + m] = tile
        if k:  # the row two tiles share: the mean of both tiles' edges
            heights[k * (m - 1)] = 0.5 * (tiles[k - 1][-1] + tile[0])
    pitch = (m - 1) * cell
    origins = np.zeros((len(names), 2), dtype=np.float32)
    origins[:, 1] = pitch * np.arange(len(names))
    spawns = origins + np.float32([spawn_x, 0.0])
    half = (float(0.5 * (tiles[0].shape[1] - 1) * cell), float(0.5 * pitch * len(names)))
    return TerrainGrid(names, heights, cell, half, (0.0, float(0.5 * pitch * (len(names) - 1))), origins, spawns)
