"""Building the G1 scene's parts before the model is finalized: the robot builder (feet-only collision, foot spheres
for footwear), footwear specs, solver capacities. ``envs.sim.G1Sim`` puts them together."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

import newton

from . import g1_model
from .config import G1EnvConfig

MENAGERIE_SPHERES = 4
"""Foot spheres per foot in the menagerie G1 (class ``foot``)."""
SOLREF_MODE_RAW = 1
"""``model.mujoco.solref_mode`` value: ``model.mujoco.solref`` is passed to MuJoCo as is."""
_CONTACTS_PER_SPHERE = {False: 1, True: 4}
"""Contacts one foot sphere may make with a plane / a heightfield (mujoco_warp keeps up to 4 per hfield pair)."""


@dataclass(frozen=True)
class FootwearSpec:
    """What the simulator writes for one footwear, both feet (0 left, 1 right), in the ankle-roll-link frame.

    Attributes:
        name: preset name.
        spheres: (2, K, 4) sphere centres and radii [m].
        mass: (2,) link mass [kg]; com: (2, 3) [m]; inertia: (2, 3, 3) about the COM [kg m^2].
        sole_point: (2, 3) sole centre on the contact plane [m].
        sole_drop: contact plane below the barefoot one [m] (pelvis raise at reset).
        sole: optional sole spring (stiffness [N/m], damping [N s/m]) per foot.
    """

    name: str
    spheres: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    sole_point: np.ndarray
    sole_drop: float
    sole: tuple[float, float] | None


@lru_cache(maxsize=32)
def footwear_spec(name: str, density_mode: str = "unified", mjcf: str | None = None) -> FootwearSpec:
    """Build (cached) the footwear preset ``name`` with ``density_mode`` (``assets.footwear.DENSITY_MODES``)."""
    from ..assets.footwear import FOOTWEAR_PRESETS, SOLE_CONTACT_ESTIMATES, build_footwear

    if name not in FOOTWEAR_PRESETS:
        raise ValueError(f"unknown footwear {name!r}; known: {sorted(FOOTWEAR_PRESETS)}")
    params = dataclasses.replace(FOOTWEAR_PRESETS[name], density_mode=density_mode)
    sides = [build_footwear(params, side, mjcf_path=mjcf) for side in ("left", "right")]
    contact = sides[0].contact or SOLE_CONTACT_ESTIMATES.get(name)
    sole_x, _, _ = g1_model.SOLE_CENTER
    return FootwearSpec(
        name=name,
        spheres=np.stack([a.collision_spheres for a in sides]).astype(np.float64),
        mass=np.array([a.mass for a in sides]),
        com=np.stack([a.com for a in sides]),
        inertia=np.stack([a.inertia for a in sides]),
        sole_point=np.array([[sole_x, 0.0, a.contact_plane_z] for a in sides]),
        sole_drop=float(sides[0].sole_drop),
        sole=None if contact is None else (contact.stiffness, contact.damping),
    )


def resolve_foot_collision(cfg: G1EnvConfig) -> str:
    """``menagerie`` or ``spheres`` for ``cfg.foot_collision`` (``auto``: menagerie iff every world is barefoot)."""
    if cfg.foot_collision != "auto":
        return cfg.foot_collision
    names = set(cfg.footwear_per_world())
    return "menagerie" if names == {"barefoot"} else "spheres"


def spheres_per_foot(foot_collision: str) -> int:
    if foot_collision == "menagerie":
        return MENAGERIE_SPHERES
    from ..assets.footwear import NUM_SPHERES

    return NUM_SPHERES


def build_g1_builder(cfg: G1EnvConfig, foot_spheres: int = MENAGERIE_SPHERES) -> tuple[newton.ModelBuilder, np.ndarray]:
    """One G1 articulation (joints in EFFORT mode, feet-only collision) in its default pose.

    Args:
        foot_spheres: collision spheres per foot (>= 4): the menagerie's 4, plus copies of its first sphere.

    Returns:
        The builder and the (2, foot_spheres) shape indices of each foot's spheres (menagerie ones first).
    """
    b = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(b)
    b.add_mjcf(str(g1_model.g1_mjcf_path(cfg.mjcf)), ignore_classes=["collision"], enable_self_collisions=False)
    if b.joint_dof_count != g1_model.DOFS_PER_WORLD or b.joint_coord_count != g1_model.COORDS_PER_WORLD:
        raise ValueError(
            f"mjcf: expected a floating-base G1 with 29 joints ({g1_model.DOFS_PER_WORLD} DOFs), "
            f"got {b.joint_dof_count} DOFs / {b.joint_coord_count} coordinates"
        )
    names = [lbl.rsplit("/", 1)[-1] for lbl in b.joint_label[1:]]
    if tuple(names) != g1_model.JOINT_NAMES:
        raise ValueError(f"mjcf: joint order differs from the G1's: {names}")
    for i in range(g1_model.NUM_JOINTS):
        b.joint_q[7 + i] = float(g1_model.DEFAULT_POSE[i])
        b.joint_target_mode[6 + i] = int(newton.JointTargetMode.EFFORT)
        b.joint_target_ke[6 + i] = 0.0
        b.joint_target_kd[6 + i] = 0.0
    b.joint_q[2] = g1_model.DEFAULT_PELVIS_HEIGHT
    return b, _foot_spheres(b, foot_spheres)


def _foot_spheres(b: newton.ModelBuilder, count: int) -> np.ndarray:
    """Shape indices (2, count) of each foot's collision spheres, adding spheres like the menagerie's as needed."""
    body_names = [lbl.rsplit("/", 1)[-1] for lbl in b.body_label]
    out = []
    for foot in g1_model.FOOT_BODIES:
        body = body_names.index(foot)
        own = [i for i in range(b.shape_count) if b.shape_body[i] == body and b.shape_type[i] == newton.GeoType.SPHERE
               and b.shape_flags[i] & int(newton.ShapeFlags.COLLIDE_SHAPES)]  # fmt: skip
        if len(own) != MENAGERIE_SPHERES:
            raise ValueError(f"mjcf: expected {MENAGERIE_SPHERES} collision spheres on {foot}, found {len(own)}")
        if count < MENAGERIE_SPHERES:
            raise ValueError(f"foot_spheres: must be >= {MENAGERIE_SPHERES}, got {count}")
        src = own[0]
        shape_cfg = newton.ModelBuilder.ShapeConfig(
            density=0.0, mu=b.shape_material_mu[src], ke=b.shape_material_ke[src], kd=b.shape_material_kd[src],
            mu_torsional=b.shape_material_mu_torsional[src], mu_rolling=b.shape_material_mu_rolling[src],
            margin=b.shape_margin[src], gap=b.shape_gap[src], collision_group=b.shape_collision_group[src],
            is_visible=False,
        )  # fmt: skip
        priority = b.custom_attributes["mujoco:geom_priority"].values.get(src, 0)
        condim = b.custom_attributes["mujoco:condim"].values.get(src, 3)
        for k in range(count - MENAGERIE_SPHERES):
            own.append(b.add_shape_sphere(
                body, xform=b.shape_transform[src], radius=float(b.shape_scale[src][0]), cfg=shape_cfg,
                label=f"{foot}_sphere_{MENAGERIE_SPHERES + k}",
                custom_attributes={"mujoco:geom_priority": int(priority), "mujoco:condim": int(condim)},
            ))  # fmt: skip
        out.append(own)
    # no self-collisions (as add_mjcf(enable_self_collisions=False) does for the imported shapes)
    colliding = [i for i in range(b.shape_count) if b.shape_flags[i] & int(newton.ShapeFlags.COLLIDE_SHAPES)]
    added = {i for foot in out for i in foot[MENAGERIE_SPHERES:]}
    for a, i in enumerate(colliding):
        for j in colliding[a + 1 :]:
            if i in added or j in added:
                b.add_shape_collision_filter_pair(i, j)
    return np.asarray(out, dtype=np.int64)


def quiet_iteration_warnings(solver) -> None:
    """Stop mujoco_warp printing "solver/linesearch iterations limit reached" from its kernels: with the few
    iterations RL uses that is routine, not a fault. Capacity overflows (constraints, contacts) still print."""
    from mujoco_warp import OverflowType

    opt = solver.mjw_model.opt
    opt.warn_overflow = int(opt.warn_overflow) & ~int(OverflowType.ITERATIONS | OverflowType.LS_ITERATIONS)


def solver_capacity(cfg: G1EnvConfig, foot_spheres: int) -> tuple[int, int]:
    """(njmax, nconmax) per world: the config's values, or sized for 2 * foot_spheres contacts (4 constraint rows
    each, pyramidal cone, condim 3) plus joint limits. For the menagerie's 4 spheres on a plane: (80, 24)."""
    contacts = 2 * foot_spheres * _CONTACTS_PER_SPHERE[cfg.terrain is not None]
    nconmax = cfg.nconmax if cfg.nconmax is not None else contacts + 16
    njmax = cfg.njmax if cfg.njmax is not None else 4 * contacts + 48
    return njmax, nconmax
