"""Re-export of :mod:`quietwalk_warp.robot` (the G1 facts moved to the ground floor; this name stays for envs/)."""

from quietwalk_warp.robot import (  # noqa: F401
    ANKLE_PITCH_BODIES,
    COORDS_PER_WORLD,
    DEFAULT_PELVIS_HEIGHT,
    DEFAULT_POSE,
    DOFS_PER_WORLD,
    FOOT_BODIES,
    GAIN_PRESETS,
    JOINT_GROUPS,
    JOINT_NAMES,
    LEFT_LEG,
    NUM_JOINTS,
    RIGHT_LEG,
    SHANK_BODIES,
    SHANK_CAPSULE_OFFSET,
    SHANK_CAPSULE_RADIUS,
    SOLE_CENTER,
    FootChains,
    foot_chains,
    g1_mjcf_path,
    gains_per_joint,
)
