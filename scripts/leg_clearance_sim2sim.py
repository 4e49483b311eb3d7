"""The env's foot-to-other-shank capsule distance (``envs.leg_clearance``) against MuJoCo C's own mesh collisions.

An exported policy walks in plain MuJoCo C with the MJCF's full collision set (``eval.sim2sim.MujocoG1``,
``collisions="mjcf"``, as ``quietwalk sim2sim --collisions mjcf``). At every physics substep this records the body
poses, MuJoCo's contacts between a foot sphere and the other leg's ``*_knee_link`` mesh (depth, normal force) and
MuJoCo's signed sphere-to-mesh distance (``mj_geomDistance``, the mesh's convex hull as its collision uses); the
capsule distance comes from the same poses through ``envs.leg_clearance.foot_shank_distance``. Reported over the
scored seconds (after ``--settle``, up to a fall): per substep and per control step (a step is a contact step if any
of its substeps had a foot-shank contact; the env samples the pose at the step's end).

    python scripts/leg_clearance_sim2sim.py quietwalk_warp/models/d1_policy.pt --command 1.2 0 0 --out result.json
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import torch


FALL_HEIGHT, FALL_TILT = 0.45, 1.22  # [m], [rad] the env's termination_height / termination_tilt (sim2sim's)


def rollout(path: str, command, seconds: float) -> dict:
    """Per substep (T*S, ...) and per control-step end (T, ...) records of the policy at ``path`` in MuJoCo C."""
    import mujoco

    from quietwalk_warp import robot
    from quietwalk_warp.eval.sim2sim import MujocoG1
    from quietwalk_warp.policies import load_policy

    pol = load_policy(path)
    sim = MujocoG1(pol.layout, ground_clearance=pol.env_config().reset_ground_clearance, collisions="mjcf")
    m, d = sim.m, sim.d
    body = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)  # noqa: E731
    bodies = [body(n) for n in (*robot.FOOT_BODIES, *robot.SHANK_BODIES, *robot.ANKLE_PITCH_BODIES)]
    knee_mesh = [next(g for g in range(m.ngeom) if m.geom_bodyid[g] == bodies[2 + f]
                      and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH and m.geom_contype[g]) for f in range(2)]
    spheres = [[g for g in sim.foot_geoms if m.geom_bodyid[g] == bodies[f]] for f in range(2)]
    table = np.array([[[*m.geom_pos[g], m.geom_size[g, 0]] for g in spheres[f]] for f in range(2)])  # (2, K, 4)
    cmd, f6 = np.asarray(command, float), np.zeros(6)

    def pose_and_mesh():
        pose = np.concatenate([d.xpos[bodies], d.xquat[bodies][:, [1, 2, 3, 0]]], axis=1)  # (6, 7) xyzw
        mesh = [min(mujoco.mj_geomDistance(m, d, g, knee_mesh[1 - f], 0.5, None) for g in spheres[f]) for f in range(2)]
        return pose, mesh

    sub = {"pose": [], "mesh": [], "depth": [], "force": []}
    end = {"pose": [], "mesh": [], "fell": []}
    obs = sim.observation()
    for _ in range(int(round(seconds / sim.dt))):
        a = np.clip(np.nan_to_num(pol(torch.as_tensor(obs[None]))[0].numpy().astype(float)), -sim.clip, sim.clip)
        sim.command = cmd
        q_des = (d.qpos[sim.qadr].copy() if sim.mode == "delta" else sim.q0) + sim.scale * a
        for _ in range(sim.decimation):  # the PD law of MujocoG1.step, the contacts read per substep
            d.qfrc_applied[:] = 0.0
            tau = sim.kp * (q_des - d.qpos[sim.qadr]) - sim.kd * d.qvel[sim.vadr]
            d.qfrc_applied[sim.vadr] = np.clip(tau, -sim.effort, sim.effort)
            mujoco.mj_step(m, d)  # its contacts and body poses are those of the substep's start
            depth, force = np.full(2, np.nan), np.zeros(2)
            for i in range(d.ncon):
                c = d.contact[i]
                if c.efc_address < 0:
                    continue
                for f in range(2):
                    if knee_mesh[1 - f] in (c.geom1, c.geom2) and {c.geom1, c.geom2} & set(spheres[f]):
                        mujoco.mj_contactForce(m, d, i, f6)
                        depth[f], force[f] = np.fmin(depth[f], c.dist), force[f] + f6[0]
            pose, mesh = pose_and_mesh()
            for k, v in (("pose", pose), ("mesh", mesh), ("depth", depth), ("force", force)):
                sub[k].append(np.asarray(v))
        sim.action, sim.steps = a, sim.steps + 1
        sim.phase = sim.clock_phase()
        sim.frames = sim.frames[1:] + [sim.frame()]
        obs = sim.observation()
        mujoco.mj_kinematics(m, d)  # the poses at the step's end, what the env's views hold after a step
        pose, mesh = pose_and_mesh()
        end["pose"].append(pose)
        end["mesh"].append(np.asarray(mesh))
        tilt = np.arccos(np.clip(sim._rot()[2, 2], -1.0, 1.0))  # the pelvis z axis against the world's
        end["fell"].append(d.qpos[2] < FALL_HEIGHT or tilt > FALL_TILT)
    out = {f"sub_{k}": np.stack(v) for k, v in sub.items()}
    out.update({f"end_{k}": np.stack(v) for k, v in end.items()})
    out["spheres"], out["substeps"], out["dt"] = table, sim.decimation, sim.dt
    return out


def capsule_distance(pose: np.ndarray, spheres: np.ndarray) -> np.ndarray:
    """(T, 2) [m] ``foot_shank_distance`` of poses (T, 6, 7) (feet, knees, ankle-pitch bodies) and spheres (2, K, 4)."""
    from quietwalk_warp.envs.leg_clearance import foot_shank_distance

    p = torch.as_tensor(pose, dtype=torch.float64)
    s = torch.as_tensor(spheres, dtype=torch.float64).expand(len(p), *spheres.shape)
    return foot_shank_distance(p[:, 0:2], s, p[:, 2:4], p[:, 4:6, :3]).numpy()


def _stats(x: np.ndarray) -> dict:
    x = np.asarray(x, float).ravel()
    if not x.size:
        return {"n": 0}
    return {"n": int(x.size), "min_mm": 1e3 * float(x.min()), "mean_mm": 1e3 * float(x.mean()),
            "max_mm": 1e3 * float(x.max())}  # fmt: skip


def compare(rec: dict, settle_s: float) -> dict:
    """Agreement of the capsule distance with MuJoCo's contacts and mesh distance over the scored time."""
    s, dt = rec["substeps"], rec["dt"]
    k0 = int(round(settle_s / dt))
    fell = np.flatnonzero(rec["end_fell"])
    k1 = int(fell[0]) if fell.size else len(rec["end_fell"])  # the step of a fall and after: not scored
    if k1 <= k0:
        raise ValueError(f"the policy fell at {k1 * dt:.2f} s, before the scored time")
    sl = slice(k0 * s, k1 * s)
    cap_sub = capsule_distance(rec["sub_pose"], rec["spheres"])[sl]
    mesh_sub, force, depth = rec["sub_mesh"][sl], rec["sub_force"][sl], rec["sub_depth"][sl]
    contact_sub = np.isfinite(depth)
    cap_end = capsule_distance(rec["end_pose"], rec["spheres"])[k0:k1]
    contact_step = contact_sub.reshape(-1, s, 2).any(1)
    cap_step_min = cap_sub.reshape(-1, s, 2).min(1)
    near_contact = np.zeros_like(contact_step)  # the steps just before and after a contact step
    near_contact[1:] |= contact_step[:-1]
    near_contact[:-1] |= contact_step[1:]
    near = mesh_sub < 0.03
    err = (cap_sub - mesh_sub)[near]
    deepest = [1e3 * float(depth[contact_sub[:, f], f].min()) if contact_sub[:, f].any() else None for f in range(2)]
    return {
        "scored_s": len(cap_end) * dt, "fell_at_s": float(k1 * dt) if fell.size else None,
        "contact_substeps_per_foot": contact_sub.sum(0).tolist(),
        "contact_steps_per_foot": contact_step.sum(0).tolist(),
        "max_contact_force_n": force.max(0).tolist(), "deepest_contact_mm": deepest,
        "substep": {"capsule_at_contact": _stats(cap_sub[contact_sub]),
                    "mesh_at_contact": _stats(mesh_sub[contact_sub]),
                    "capsule_elsewhere": _stats(cap_sub[~contact_sub]),
                    "capsule_le_0_without_contact": int((cap_sub[~contact_sub] <= 0).sum()),
                    "capsule_le_0_with_mesh_above_5mm": int(((cap_sub <= 0) & (mesh_sub > 0.005)).sum()),
                    "error_vs_mesh_within_3cm": {"n": int(near.sum()), "mean_mm": 1e3 * float(err.mean()),
                                                 "abs_p95_mm": 1e3 * float(np.percentile(np.abs(err), 95))}},
        "step": {"capsule_end_at_contact_steps": _stats(cap_end[contact_step]),
                 "capsule_step_min_at_contact_steps": _stats(cap_step_min[contact_step]),
                 "capsule_step_min_elsewhere": _stats(cap_step_min[~contact_step]),
                 "steps_within_5mm_without_contact": int((cap_step_min[~contact_step] < 0.005).sum()),
                 "of_them_next_to_a_contact_step": int((near_contact & ~contact_step & (cap_step_min < 0.005)).sum()),
                 "capsule_end_elsewhere": _stats(cap_end[~contact_step]),
                 "capsule_end_le_0_without_contact": int((cap_end[~contact_step] <= 0).sum()),
                 "capsule_end_elsewhere_p1_mm": 1e3 * float(np.percentile(cap_end[~contact_step], 1)),
                 "mesh_end_at_contact_steps": _stats(rec["end_mesh"][k0:k1][contact_step])},
    }  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policy")
    ap.add_argument("--command", type=float, nargs=3, default=(1.2, 0.0, 0.0), metavar=("VX", "VY", "WZ"))
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--settle", type=float, default=2.0, help="[s] not scored (the start from rest), as sim2sim")
    ap.add_argument("--out", help="write the result JSON here")
    args = ap.parse_args(argv)
    result = {"policy": args.policy, "command": list(args.command), "seconds": args.seconds, "settle_s": args.settle,
              **compare(rollout(args.policy, args.command, args.seconds), args.settle)}  # fmt: skip
    text = json.dumps(result, indent=1)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
