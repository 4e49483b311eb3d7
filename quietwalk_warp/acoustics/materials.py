"""Acoustic and contact data: footwear stacks and floor surfaces, each value with its source or marked as an estimate.

Values marked (est.) are engineering estimates inside the ranges of /work/shared/reference/acoustics-footwear-viz.md
(itself marked there as estimates); they are for relative comparison, not calibrated. Every preset can be replaced by
building your own ``Footwear`` / ``Surface`` or by overriding the effective contact stiffness and damping in
``NoiseConfig``.

Contact stiffness of a compliant layer loaded over area A with perimeter P (thickness h):

    k = E_c A / h,   E_c = E (1 + 2 kappa S^2),   S = A / (P h)

(Gent & Lindley 1959 compression modulus of a bonded, nearly incompressible rubber pad; kappa = 0 for foams and pile,
which are compressible). A floor's soft top layer is loaded over the footwear's contact area grown by h/2 on each side
(load spreading, est.). The floor structure itself adds the indentation stiffness of a circular punch on a half-space,
k = 2 E* a (E* = E / (1 - nu^2), a = sqrt(A / pi)) using its surface modulus. All springs act in series with complex
stiffness k (1 + i eta): the effective loss factor of the stack is Im/Re of the series result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "AIR_DENSITY",
    "FOOTWEAR",
    "Footwear",
    "Layer",
    "Plate",
    "SOUND_SPEED",
    "SURFACES",
    "Surface",
    "get_footwear",
    "get_surface",
    "series_stiffness",
]

AIR_DENSITY = 1.2
"""Air density rho0 [kg/m^3] (20 degC)."""
SOUND_SPEED = 343.0
"""Speed of sound c0 [m/s] (20 degC)."""


def _positive(name: str, value: float, *, allow_zero: bool = False) -> None:
    ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
    if not ok:
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'} and finite, got {value!r}")


@dataclass(frozen=True)
class Layer:
    """A compliant layer in a contact stack (sole, heel top lift, carpet pile, mat foam)."""

    name: str
    youngs_modulus_pa: float
    """Young's modulus E [Pa] (dynamic, small strain)."""
    thickness_m: float
    """Layer thickness h [m]."""
    loss_factor: float
    """Material loss factor eta [-] (damping ratio ~ eta / 2 at resonance)."""
    shape_coefficient: float = 0.0
    """Gent-Lindley kappa [-] for bonded rubber (0.5-0.9 with hardness); 0 for compressible foams and pile."""
    max_strain: float | None = None
    """Compressive strain [-] at which the layer bottoms out (foams, pile); None: never within walking loads."""
    source: str = ""

    def __post_init__(self) -> None:
        _positive(f"Layer({self.name}).youngs_modulus_pa", self.youngs_modulus_pa)
        _positive(f"Layer({self.name}).thickness_m", self.thickness_m)
        _positive(f"Layer({self.name}).loss_factor", self.loss_factor, allow_zero=True)
        _positive(f"Layer({self.name}).shape_coefficient", self.shape_coefficient, allow_zero=True)
        if self.max_strain is not None and not (0.0 < self.max_strain <= 1.0):
            raise ValueError(f"Layer({self.name}).max_strain must be in (0, 1], got {self.max_strain}")

    def stiffness(self, area_m2: float, perimeter_m: float) -> float:
        """Compression stiffness k = E_c A / h [N/m] over a loaded patch of area [m^2] and perimeter [m]."""
        shape_factor = area_m2 / (perimeter_m * self.thickness_m)
        e_c = self.youngs_modulus_pa * (1.0 + 2.0 * self.shape_coefficient * shape_factor**2)
        return e_c * area_m2 / self.thickness_m

    @property
    def max_compression_m(self) -> float | None:
        """Compression [m] at which the layer bottoms out, or None."""
        return None if self.max_strain is None else self.max_strain * self.thickness_m


@dataclass(frozen=True)
class Footwear:
    """What lies between the (rigid) robot foot and the floor at touchdown: layers in series over a contact patch."""

    name: str
    layers: tuple[Layer, ...]
    contact_area_m2: float
    """Patch loaded at touchdown [m^2] (heel region for shoes, heel tip for high heels)."""
    contact_perimeter_m: float
    """Perimeter of that patch [m] (for the rubber shape factor)."""
    added_mass_kg: float = 0.0
    """Mass [kg] the shoe adds to the effective impacting mass."""
    source: str = ""

    def __post_init__(self) -> None:
        if not self.layers:
            raise ValueError(f"Footwear({self.name}).layers must not be empty")
        _positive(f"Footwear({self.name}).contact_area_m2", self.contact_area_m2)
        _positive(f"Footwear({self.name}).contact_perimeter_m", self.contact_perimeter_m)
        _positive(f"Footwear({self.name}).added_mass_kg", self.added_mass_kg, allow_zero=True)
        if self.contact_perimeter_m < 2.0 * math.sqrt(math.pi * self.contact_area_m2) * 0.999:
            raise ValueError(f"Footwear({self.name}).contact_perimeter_m is below that of a circle of the same area")


@dataclass(frozen=True)
class Plate:
    """The floor structure: a thin plate of given material (radiation, mobility, modes)."""

    name: str
    youngs_modulus_pa: float
    """Bending (in-plane) Young's modulus [Pa]."""
    density_kg_m3: float
    thickness_m: float
    poisson_ratio: float
    loss_factor: float
    """Internal loss factor eta_int [-]."""
    edge_loss: float
    """c in eta_tot(f) = eta_int + c / sqrt(f) [sqrt(Hz)]: losses into connected structure (EN 12354-1 uses 1.0)."""
    surface_modulus_pa: float
    """Modulus [Pa] for local indentation under the contact (across the grain for wood)."""
    panel_size_m: tuple[float, float] = (4.0, 5.0)
    """Floor panel (room) size [m] for the radiation efficiency below coincidence (est.)."""
    source: str = ""

    def __post_init__(self) -> None:
        for f in ("youngs_modulus_pa", "density_kg_m3", "thickness_m", "surface_modulus_pa"):
            _positive(f"Plate({self.name}).{f}", getattr(self, f))
        _positive(f"Plate({self.name}).loss_factor", self.loss_factor, allow_zero=True)
        _positive(f"Plate({self.name}).edge_loss", self.edge_loss, allow_zero=True)
        if not (0.0 <= self.poisson_ratio < 0.5):
            raise ValueError(f"Plate({self.name}).poisson_ratio must be in [0, 0.5), got {self.poisson_ratio}")
        if len(self.panel_size_m) != 2 or min(self.panel_size_m) <= 0.0:
            raise ValueError(f"Plate({self.name}).panel_size_m must be two positive lengths, got {self.panel_size_m}")
        if self.loss_factor == 0.0 and self.edge_loss == 0.0:
            raise ValueError(f"Plate({self.name}) needs loss_factor or edge_loss > 0 (an undamped floor rings forever)")

    @property
    def mass_per_area(self) -> float:
        """m'' [kg/m^2]."""
        return self.density_kg_m3 * self.thickness_m

    @property
    def bending_stiffness(self) -> float:
        """B = E h^3 / (12 (1 - nu^2)) [N m]."""
        return self.youngs_modulus_pa * self.thickness_m**3 / (12.0 * (1.0 - self.poisson_ratio**2))

    @property
    def coincidence_frequency_hz(self) -> float:
        """f_c = c0^2 / (2 pi) sqrt(m'' / B) [Hz]."""
        return SOUND_SPEED**2 / (2.0 * math.pi) * math.sqrt(self.mass_per_area / self.bending_stiffness)

    @property
    def point_impedance(self) -> float:
        """Z = 8 sqrt(B m'') [N s/m]: drive-point impedance of the infinite plate (real, frequency independent)."""
        return 8.0 * math.sqrt(self.bending_stiffness * self.mass_per_area)

    def loss_factor_at(self, f_hz):
        """eta_tot(f) = eta_int + edge_loss / sqrt(f) [-] (f in Hz, scalar or array)."""
        import numpy as np

        return self.loss_factor + self.edge_loss / np.sqrt(np.asarray(f_hz, dtype=float))

    def indentation_stiffness(self, area_m2: float) -> float:
        """Local contact stiffness 2 E* a [N/m] of a circular punch of area [m^2] on the floor surface."""
        a = math.sqrt(area_m2 / math.pi)
        return 2.0 * self.surface_modulus_pa / (1.0 - self.poisson_ratio**2) * a


@dataclass(frozen=True)
class Surface:
    """A floor: a structural plate with an optional soft top layer (carpet pile, yoga mat)."""

    name: str
    plate: Plate
    top_layer: Layer | None = None
    source: str = ""


def series_stiffness(parts: list[tuple[float, float]]) -> tuple[float, float]:
    """Combine springs (k [N/m], eta [-]) in series with complex stiffness k (1 + i eta); returns (Re k, eta)."""
    if not parts:
        raise ValueError("series_stiffness needs at least one spring")
    compliance = sum(1.0 / (k * complex(1.0, eta)) for k, eta in parts)
    k_total = 1.0 / compliance
    return k_total.real, k_total.imag / k_total.real


# --- Layers ------------------------------------------------------------------------------------------------------
_RUBBER_60 = dict(youngs_modulus_pa=3.6e6, loss_factor=0.10, shape_coefficient=0.57)
_RUBBER_70 = dict(youngs_modulus_pa=5.5e6, loss_factor=0.10, shape_coefficient=0.53)
_RUBBER_SRC = "E: reference md (Shore A 60/70 -> 3.6/5.5 MPa); kappa: Gent-Lindley table; eta 0.1 (est.)"

G1_SOLE_PAD = Layer("g1_sole_rubber", thickness_m=0.005, source=f"5 mm rubber pad (est.); {_RUBBER_SRC}", **_RUBBER_60)
SKATE_CUPSOLE = Layer(
    "vulcanised_rubber", thickness_m=0.010, source=f"flat vulcanised sole 8-12 mm (reference md); {_RUBBER_SRC}",
    **_RUBBER_60,
)  # fmt: skip
SKATE_INSOLE = Layer(
    "foam_insole", youngs_modulus_pa=1.5e6, thickness_m=0.005, loss_factor=0.30, max_strain=0.7,
    source="PU/EVA insole 5 mm, E 1.5 MPa, eta 0.3 (est.)",
)  # fmt: skip
SNEAKER_OUTSOLE = Layer("rubber_outsole", thickness_m=0.004, source=f"outsole 3-5 mm (reference md); {_RUBBER_SRC}",
                        **_RUBBER_70)  # fmt: skip
SNEAKER_MIDSOLE = Layer(
    "eva_midsole", youngs_modulus_pa=2.75e6, thickness_m=0.025, loss_factor=0.25, max_strain=0.6,
    source="EVA E 2.5-3 MPa (reference md); 25 mm heel stack (reference md example); eta 0.25 (est.)",
)  # fmt: skip
HEEL_TOP_LIFT = Layer(
    "heel_top_lift", youngs_modulus_pa=44e6, thickness_m=0.003, loss_factor=0.10, shape_coefficient=0.50,
    source="TPU top lift Shore A 95 -> E 44 MPa (reference md, upper end); 3 mm, eta 0.1, kappa 0.5 (est.)",
)  # fmt: skip
CARPET_PILE = Layer(
    "carpet_pile", youngs_modulus_pa=0.3e6, thickness_m=0.008, loss_factor=0.30, max_strain=0.7,
    source="carpet E 0.1-1 MPa, 5-10 mm (reference md): 0.3 MPa, 8 mm; eta 0.3, bottoms at 70% (est.)",
)  # fmt: skip
YOGA_MAT_FOAM = Layer(
    "yoga_mat_foam", youngs_modulus_pa=0.5e6, thickness_m=0.006, loss_factor=0.40, max_strain=0.6,
    source="yoga mat E 0.1-1 MPa, 3-15 mm (reference md): 0.5 MPa, 6 mm; PVC/TPE foam eta 0.4 (est.)",
)  # fmt: skip

# --- Footwear ----------------------------------------------------------------------------------------------------
FOOTWEAR: dict[str, Footwear] = {
    "barefoot": Footwear(
        "barefoot", (G1_SOLE_PAD,), contact_area_m2=10e-4, contact_perimeter_m=0.13,
        source="G1 foot: rubber pad, heel-edge patch 4 x 2.5 cm at touchdown (est.)",
    ),
    "skate_shoe": Footwear(
        "skate_shoe", (SKATE_INSOLE, SKATE_CUPSOLE), contact_area_m2=30e-4, contact_perimeter_m=0.22,
        added_mass_kg=0.45, source="flat sole, heel region 6 x 5 cm (est.); shoe 0.45 kg (est.)",
    ),
    "sneaker": Footwear(
        "sneaker", (SNEAKER_MIDSOLE, SNEAKER_OUTSOLE), contact_area_m2=30e-4, contact_perimeter_m=0.22,
        added_mass_kg=0.30, source="30 cm^2 heel (reference md example); shoe 0.30 kg (est.)",
    ),
    "high_heel": Footwear(
        "high_heel", (HEEL_TOP_LIFT,), contact_area_m2=1e-4, contact_perimeter_m=2.0 * math.sqrt(math.pi * 1e-4),
        added_mass_kg=0.30, source="heel tip ~1 cm^2 round (reference md); stem rigid (est.); shoe 0.30 kg (est.)",
    ),
}  # fmt: skip
"""Footwear presets by name (the names used in rollout ``meta['footwear']``)."""

# --- Surfaces ----------------------------------------------------------------------------------------------------
CONCRETE_SLAB = Plate(
    "concrete_150mm", youngs_modulus_pa=30e9, density_kg_m3=2400.0, thickness_m=0.15, poisson_ratio=0.2,
    loss_factor=0.01, edge_loss=1.0, surface_modulus_pa=30e9,
    source="E 25-40 GPa (reference md); 150 mm slab, rho 2400 (reference md example); eta_int 0.01 + 1/sqrt(f) "
    "(EN 12354-1 in-situ heavy element; ~0.04 at 1 kHz, within zeta 0.02-0.07 of the reference md)",
)  # fmt: skip
WOOD_FLOOR = Plate(
    "wood_boards_22mm", youngs_modulus_pa=10e9, density_kg_m3=700.0, thickness_m=0.022, poisson_ratio=0.3,
    loss_factor=0.02, edge_loss=0.1, surface_modulus_pa=1.0e9,
    source="hardwood E 10-14 GPa, eta 0.01-0.05 (reference md): 10 GPa, eta 0.02; 22 mm boards rho 700, "
    "across-grain indentation modulus 1 GPa, edge loss 0.1 (est.)",
)  # fmt: skip

SURFACES: dict[str, Surface] = {
    "concrete": Surface("concrete", CONCRETE_SLAB, None, source="bare slab"),
    "wood": Surface("wood", WOOD_FLOOR, None, source="wood boards as the radiating plate (est.)"),
    "carpet": Surface("carpet", CONCRETE_SLAB, CARPET_PILE, source="carpet on the concrete slab (est.)"),
    "yoga_mat": Surface("yoga_mat", CONCRETE_SLAB, YOGA_MAT_FOAM, source="yoga mat on the concrete slab (est.)"),
}
"""Surface presets by name (the names used in rollout ``meta['surface']``)."""


def get_footwear(name: str | Footwear) -> Footwear:
    """A footwear preset by name (or pass a ``Footwear`` through); unknown names list the known ones."""
    if isinstance(name, Footwear):
        return name
    try:
        return FOOTWEAR[str(name)]
    except KeyError:
        raise ValueError(f"unknown footwear {name!r}; known: {sorted(FOOTWEAR)}") from None


SURFACE_ALIASES = {"flat": "concrete"}
"""The simulator's default rigid ``flat`` ground is scored as concrete (a heavy, stiff slab)."""


def get_surface(name: str | Surface) -> Surface:
    """A surface preset by name (or pass a ``Surface`` through); unknown names list the known ones."""
    if isinstance(name, Surface):
        return name
    name = SURFACE_ALIASES.get(str(name), str(name))
    try:
        return SURFACES[name]
    except KeyError:
        raise ValueError(f"unknown surface {name!r}; known: {sorted(SURFACES)}") from None
