"""The reset lift: how far a reset world's pelvis must rise so that no foot collision sphere starts in the ground.

A noisy reset pose (``G1EnvConfig.reset_joint_noise``; at 0.1 rad a pitched foot's lowest point goes down to ~2 cm)
can put a foot into the floor; a plane pushes it out gently, but a heightfield's prism contacts can throw the robot
off in its first step. ``G1Env`` therefore measures, after writing the noisy pose, each world's lowest foot collision
point and raises the pelvis until that point is ``reset_ground_clearance`` above the ground, never lowering it.

The ground at a spawn is z = 0 in both floors: the ground plane lies at z = 0, and a terrain tile is shifted so that
its highest point within ``surfaces.SPAWN_RADIUS`` of the spawn is at z = 0 (feet start well inside that disc), so
a foot above z = 0 is above the heightfield too.

The feet collide through spheres only (``sim_build``: the menagerie's 4 or the footwear's K = 8 per foot); a
sphere's lowest point is its centre's z minus its radius, whatever the foot's tilt. Everything is torch on the env's
device for all worlds, applied through the reset mask (no host sync), so it runs inside the captured step graph.
"""

from __future__ import annotations

import newton
import numpy as np
import torch
import warp as wp


def lowest_foot_point(body_q: torch.Tensor, foot_body: torch.Tensor, centres: torch.Tensor,
                      radii: torch.Tensor) -> torch.Tensor:  # fmt: skip
    """World z [m] of each world's lowest foot collision point, (N,).

    Args:
        body_q: (N, B, 7) body poses, position [m] then quaternion (x, y, z, w).
        foot_body: (2,) long, the foot bodies' indices into B (left, right).
        centres: (N, 2, K, 3) [m] the feet's collision-sphere centres in their foot body's frame.
        radii: (N, 2, K) [m] the spheres' radii.
    """
    pose = body_q[:, foot_body]  # (N, 2, 7)
    pz = pose[..., 2:3]
    x, y, z, w = (pose[..., 3 + i : 4 + i] for i in range(4))
    # third row of the rotation matrix: a local point's world z offset
    row = torch.stack([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)], dim=-1)
    sphere_z = pz + (row * centres).sum(-1)  # (N, 2, K)
    return (sphere_z - radii).amin(dim=(1, 2))


class ResetLift:
    """Torch views of the simulator's foot spheres (``shape_transform``, ``shape_scale``: footwear switches rewrite
    them in place, so a lift reads the current footwear) and the lift they call for, with the clearance and margin
    read from ``cfg`` (a ``G1EnvConfig``) at each call."""

    def __init__(self, sim, cfg, device: torch.device):
        shapes = np.asarray(sim.foot_shapes)  # (N, 2, K) shape indices
        body = sim.model.shape_body.numpy()
        collide = sim.model.shape_flags.numpy() & int(newton.ShapeFlags.COLLIDE_SHAPES)
        feet = np.asarray(sim.foot_body)[None, :] + sim.bodies_per_world * np.arange(len(shapes))[:, None]
        on_feet = np.flatnonzero(np.isin(body, feet.ravel()) & (collide != 0))
        self._spheres_only = set(on_feet.tolist()) == set(shapes.ravel().tolist())
        self.cfg = cfg
        self._shapes = torch.as_tensor(shapes, dtype=torch.long, device=device)
        self._foot_body = torch.as_tensor(sim.foot_body, dtype=torch.long, device=device)
        self._xform = wp.to_torch(sim.model.shape_transform)  # (S, 7) in the body frame
        self._scale = wp.to_torch(sim.model.shape_scale)  # (S, 3), a sphere's radius first

    def lift(self, body_q: torch.Tensor) -> torch.Tensor:
        """(N,) [m] >= 0: the pelvis raise that puts each world's lowest foot point ``cfg.reset_ground_clearance``
        above the ground, measured on ``body_q`` (N, B, 7) whose pelvis already carries ``cfg.reset_height_margin``
        (which so stays an extra height on top of the lift)."""
        if not self._spheres_only:
            raise ValueError("reset_ground_clearance: the feet carry collision shapes other than their spheres "
                             "(the lift measures spheres only); set it to 0")  # fmt: skip
        centres = self._xform[self._shapes, :3]
        radii = self._scale[self._shapes, 0]
        low = lowest_foot_point(body_q, self._foot_body, centres, radii) - self.cfg.reset_height_margin
        return (self.cfg.reset_ground_clearance - low).clamp_(min=0.0)

    def raise_pelvis(self, joint_q: torch.Tensor, body_q: torch.Tensor, mask: torch.Tensor) -> None:
        """Add the lift to the pelvis z of the worlds in ``mask`` (N,) bool, in place in ``joint_q`` (N, 36); the
        other worlds keep every bit. ``body_q`` (N, B, 7) is the forward kinematics of ``joint_q``; run it again
        afterwards (the bodies are not moved here)."""
        z = joint_q[:, 2]
        z.copy_(torch.where(mask, z + self.lift(body_q), z))
