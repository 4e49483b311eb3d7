"""Public read-only views of a ``G1Env`` beyond its per-step torch buffers (the class docstring lists those).

Measurement code (``quietwalk_warp.eval``: observers, the recorder, pushes) reads the env through these and the
documented buffers only, never through ``env.sim`` or underscored attributes, so the simulator's internals can change
without touching it. The views share memory with the simulator state (no copies): read them after ``step()`` /
``reset()``; clone what must outlive the next step.
"""

from __future__ import annotations

import torch


class EnvViews:
    """Mixed into ``G1Env``: properties over its simulator (``self.sim``) and buffers set up in ``G1Env.__init__``."""

    @property
    def body_poses(self) -> torch.Tensor:
        """(N, B, 7) every body's world pose: position [m] then orientation quaternion (x, y, z, w); body order as
        ``body_names``. A view of the physics state (valid after the step, overwritten by the next)."""
        return self._body_q

    @property
    def body_positions(self) -> torch.Tensor:
        """(N, B, 3) [m] every body's world position (the first three entries of ``body_poses``)."""
        return self._body_q[..., :3]

    @property
    def body_names(self) -> list[str]:
        """(B,) the bodies' names (the MJCF's), in the order of ``body_poses``."""
        return list(self.sim.body_names)

    @property
    def foot_body_index(self) -> list[int]:
        """(2,) indices into ``body_names`` of the (left, right) ankle-roll links, the feet the GRF buffers refer to."""
        return list(self.sim.foot_body)

    @property
    def foot_spheres(self) -> torch.Tensor:
        """(N, 2, K, 4) each world's foot collision spheres (left, right foot; K per foot): centre in the foot body's
        frame [m] and radius [m], as its footwear set them. A view of the simulator's table (a footwear switch
        rewrites it in place)."""
        view = self.__dict__.get("_foot_spheres_view")
        if view is None:
            import warp as wp

            view = self.__dict__["_foot_spheres_view"] = wp.to_torch(self.sim.foot_spheres)
        return view

    @property
    def leg_clearance(self) -> torch.Tensor:
        """(N, 2) [m] each foot's signed distance (sphere surface to capsule surface, < 0: penetration) to the OTHER
        leg's shank, a capsule fitted to the MJCF's knee-link mesh, which the env does not collide
        (``envs.leg_clearance``). A new tensor, computed from the current poses."""
        from .leg_clearance import leg_clearance

        return leg_clearance(self)

    @property
    def sim_dt(self) -> float:
        """[s] the physics substep (``dt`` / ``cfg.decimation``); the per-substep buffers are sampled at 1 / sim_dt."""
        return float(self.cfg.sim_dt)

    @property
    def world_mass_kg(self) -> torch.Tensor:
        """(N,) [kg] each world's total mass: robot, its footwear and (with domain randomization) the pelvis payload.
        A new tensor on ``device`` (one host-to-device copy: for set-up and analysis, not inside a captured step)."""
        mass = torch.as_tensor(self.sim.world_mass, dtype=torch.float32, device=self.device)
        dr = self.domain_rand
        return mass + dr.added_mass if dr.enabled else mass

    @property
    def touchdown_speed(self) -> torch.Tensor:
        """(N, 2) [m/s] each foot's vertical approach speed at a touchdown this step (-v_z of the sole at the end of
        the step before contact), 0 where the foot did not touch down."""
        return self._touchdown_speed

    @property
    def sole_drop(self) -> torch.Tensor:
        """(N,) [m] extra pelvis height at reset for each world's footwear (leg-length compensation: the asset's
        ``sole_drop``, so the feet start exactly as high above the floor as barefoot)."""
        return self._sole_drop

    @property
    def spawn_origin(self) -> torch.Tensor:
        """(N, 2) float32 [m] the world xy each world's pelvis is reset to: its terrain tile's spawn, the tile's
        centre + (``terrain_spawn_x``, 0) (0 on flat ground). Positions (``body_poses``, ``sole_pos``) are
        world-frame: subtract it for distances walked from the spawn. A clone (the env's own copy stays untouched)."""
        return self._spawn_origin.clone()

    @property
    def log(self) -> dict[str, torch.Tensor]:
        """The latest logged values, name -> 0-d tensor on ``device`` (rsl-rl's ``extras["log"]``: ``Episode_Reward/*``
        per second of the episodes that ended last, ``Episode_Termination/*``, ``Metrics/*``). Live views: read (or
        ``float()``) them before the next step."""
        return self._log

    def add_base_velocity(self, dv: torch.Tensor) -> None:
        """Add ``dv`` (N, 3) [m/s], world frame, to each pelvis' linear velocity (a push as a velocity change). It
        acts from the next ``step()`` on; ``base_lin_vel`` (pelvis frame) shows it after that step."""
        if dv.shape != (self.num_envs, 3):
            raise ValueError(f"dv: expected shape ({self.num_envs}, 3), got {tuple(dv.shape)}")
        self._joint_qd[:, :3] += dv.to(self._joint_qd.device, self._joint_qd.dtype)
