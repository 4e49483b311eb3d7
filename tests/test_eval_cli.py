"""``quietwalk eval --tiny`` end to end (tables and figures) and ``quietwalk sim2sim`` on the shipped policy."""

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import torch

from quietwalk_warp.cli import main

MODELS = Path(__file__).resolve().parents[1] / "quietwalk_warp" / "models"


def _two_policies(tmp_path):
    out = []
    for name in ("d1_a", "d1_b"):
        for ext in (".pt", ".json"):
            shutil.copy(MODELS / f"d1_policy{ext}", tmp_path / f"{name}{ext}")
        out.append(str(tmp_path / f"{name}.pt"))
    return out


def test_eval_paper_tiny_writes_tables_and_figures(tmp_path, capsys):
    out = tmp_path / "eval"
    pols = _two_policies(tmp_path)
    assert main(["eval", *pols, "--tiny", "--footwear", "barefoot", "sneaker", "--floors", "concrete", "wood",
                 "--alpha", "0", "1e-5", "--grf-predictor", "c1", "--out", str(out)]) == 0  # fmt: skip
    rows = list(csv.DictReader(open(out / "paper.csv")))
    cells = {f"{fw}/{fl}" for fw in ("barefoot", "sneaker") for fl in ("concrete", "wood")}
    assert {(r["policy"], r["cell"]) for r in rows} == {(p, c) for p in ("d1_a", "d1_b") for c in cells}
    r = next(r for r in rows if r["policy"] == "d1_a" and r["cell"] == "barefoot/wood")
    assert 40 < float(r["mnl_dba_mean"]) < float(r["pnl_dba_mean"]) < 200  # MNL below PNL, plausible levels
    assert float(r["landing_force_n_mean"]) > 100 and float(r["touchdowns_per_foot_per_s_mean"]) > 0
    # every column of the issue, with its std, and the run's provenance on each row
    for k in ("peak_grf_n", "mean_grf_n", "touchdown_speed_m_s", "mean_velocity_error_m_s",
              "mean_yaw_rate_error_rad_s", "fall_rate", "duty_factor", "swing_clearance_m", "grf_pred_rmse_n"):
        assert r[f"{k}_mean"] != "" and float(r[f"{k}_std"]) == 0.0, k  # one trial: std 0
    assert 0 < float(r["grf_pred_rmse_n_mean"]) < float(r["peak_grf_n_mean"])
    assert 0.05 < float(r["strike_speed_m_s_mean"]) < 3.0  # the 500 Hz windows' striking speed, beside the 50 Hz one
    assert 0.68 < float(r["impact_mass_kg_mean"]) < 20.0  # the mass its collisions arrested: more than the bare foot
    assert r["git"] and r["trials"] == "1" and r["policy_path"].endswith("d1_a.pt") and r["grf_model"] == "c1"
    assert float(r["alpha"]) == 0.0
    js = json.loads((out / "paper.json").read_text())
    assert js["config"]["git"] and js["config"]["trials"] == 1 and js["policies"]["d1_a"]["env_config"]["num_envs"] == 4
    assert js["policies"]["d1_b"]["alpha"] == 1e-5
    md = (out / "paper.md").read_text()
    assert "| d1_b | sneaker/wood |" in md and "MNL [dBA]" in md and "GRF pred. RMSE [N]" in md and "α = 1e-05" in md
    for fig in ("fig6_noise_by_floor", "fig7_footwear_floor", "grf_overlay", "alpha_tradeoff"):
        assert (out / f"{fig}.png").stat().st_size > 10_000 and (out / f"{fig}.svg").is_file()
    # the same policy twice, same seeds: identical rows
    b = next(r for r in rows if r["policy"] == "d1_b" and r["cell"] == "barefoot/wood")
    assert r["mnl_dba_mean"] == b["mnl_dba_mean"]
    # the trade-off plot from the JSON of runs (their recorded alphas)
    assert main(["tradeoff", str(out / "paper.json"), "--out", str(tmp_path / "sweep")]) == 0
    assert (tmp_path / "sweep.png").stat().st_size > 10_000
    assert main(["tradeoff", str(out / "paper.json"), "--alpha", "1"]) == 2  # one alpha for two policies


def test_eval_suite_judges_the_shipped_walk_by_its_gait(tmp_path, capsys):
    """The shipped D1 walks (the shuffle it replaced failed here on touchdowns per foot per second): standing
    passes, the 1.2 m/s walk is judged on its gait metrics and steps at a walking cadence, the robustness block
    runs; an unknown command is a one-line error."""
    out = tmp_path / "suite"
    assert main(["eval", str(MODELS / "d1_policy.pt"), "--protocol", "suite", "--tiny", "--suite-commands", "stand",
                 "forward_1.2", "--out", str(out)]) == 0  # fmt: skip
    js = json.loads((out / "suite.json").read_text())
    judged = js["policies"]["d1_policy"]["judged"]
    assert judged["stand/barefoot/concrete"]["pass"]
    walk = judged["forward_1.2/barefoot/concrete"]
    assert "touchdowns_per_foot_per_s" not in walk["gait_failed"] and "swing_duration_s" not in walk["gait_failed"]
    assert "robust/latency_40ms" in judged
    assert main(["eval", str(MODELS / "d1_policy.pt"), "--protocol", "suite", "--tiny", "--suite-commands",
                 "moonwalk", "--out", str(out)]) == 2  # fmt: skip
    assert "moonwalk" in capsys.readouterr().err


def test_the_figures_of_a_shod_only_evaluation_use_its_footwear():
    from quietwalk_warp.eval_cli import figure_footwear

    cells = lambda *names: {"cells": {n: {} for n in names}}  # noqa: E731
    assert figure_footwear({"policies": {"a": cells("sneaker/wood", "barefoot/wood")}}) == "barefoot"
    assert figure_footwear({"policies": {"a": cells("sneaker/wood", "sneaker/carpet"), "b": cells("sneaker/wood")}}) \
        == "sneaker"


def test_sim2sim_runs_a_second_and_matches_the_envs_first_observations():
    from quietwalk_warp.eval.cells import Cell, build_env
    from quietwalk_warp.eval.rollout import rollout
    from quietwalk_warp.eval.sim2sim import ENV_SIDE, mujoco_rollout
    from quietwalk_warp.policies import load_policy

    pol = load_policy(MODELS / "d1_policy.pt")
    env = build_env(pol, [Cell("s", (1.2, 0.0, 0.0), "barefoot", "flat")], trials=1, seconds=1.0,
                    env_overrides=ENV_SIDE)  # fmt: skip
    seen = [env.get_observations()["policy"][0].clone()]

    class Obs:
        def start(self, env, steps):
            pass

        def observe(self, env, info):
            seen.append(env.get_observations()["policy"][0].clone())

    rollout(env, pol, 5, [Obs()])
    mj = mujoco_rollout(pol, np.array([1.2, 0.0, 0.0]), 50)
    assert not mj["fell"] and mj["obs"].shape == (51, 588)
    torch.testing.assert_close(torch.as_tensor(mj["obs"][:6]), torch.stack(seen), atol=1e-3, rtol=0)
    v = mj["base_lin_vel"][25:, 0, 0].mean()
    assert 0.8 < v < 1.5  # it walks forward in MuJoCo C too


def _colliding_geoms(m, mjw=None):
    """[(body, type, condim, priority, pos, radius, friction, solref, solimp, margin)] of the robot's colliding geoms,
    and the colliding world geoms' types: from a MuJoCo model (``mjw``: mujoco_warp's per-world values, world 0)."""
    import mujoco

    from quietwalk_warp.robot import FOOT_BODIES

    def field(name):
        v = getattr(m, name)
        w = None if mjw is None else getattr(mjw, name, None)
        w = None if w is None else w.numpy()
        return w[0] if w is not None and w.ndim == v.ndim + 1 else v

    f = {k: field(k) for k in ("geom_pos", "geom_size", "geom_friction", "geom_solref", "geom_solimp", "geom_margin")}
    robot, world = [], []
    for g in range(m.ngeom):
        if not (m.geom_contype[g] or m.geom_conaffinity[g]):
            continue
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or "world"
        if m.geom_bodyid[g] == 0:
            world.append(int(m.geom_type[g]))
            continue
        body = next((name for name in FOOT_BODIES if body.endswith(name)), body)  # the env's names are paths
        values = np.concatenate([f["geom_pos"][g], f["geom_size"][g][:1], f["geom_friction"][g], f["geom_solref"][g],
                                 f["geom_solimp"][g], [f["geom_margin"][g]]])  # fmt: skip
        robot.append((body, int(m.geom_type[g]), int(m.geom_condim[g]), int(m.geom_priority[g]),
                      *(round(float(v), 6) for v in values)))  # fmt: skip
    return sorted(robot), sorted(world)


def test_sim2sim_collides_what_the_env_collides():
    """MuJoCo C's collision set is the env's (the 4 foot spheres per foot, their contact parameters, against the
    floor): with the MJCF's meshes the D1's swing foot struck the other shank and read as a touchdown."""
    from quietwalk_warp.eval.cells import Cell, build_env
    from quietwalk_warp.eval.sim2sim import ENV_SIDE, MujocoG1
    from quietwalk_warp.policies import load_policy

    pol = load_policy(MODELS / "d1_policy.pt")
    env = build_env(pol, [Cell("s", (1.2, 0.0, 0.0), "barefoot", "flat")], trials=1, seconds=1.0,
                    env_overrides=ENV_SIDE)  # fmt: skip
    env_geoms = _colliding_geoms(env.sim.solver.mj_model, env.sim.solver.mjw_model)
    mj = MujocoG1(pol.layout).m
    assert len(env_geoms[0]) == 8 and env_geoms[1] == [0]  # 8 foot spheres, one plane
    assert _colliding_geoms(mj) == env_geoms
    robot = np.flatnonzero(mj.geom_bodyid > 0)
    ct, ca = mj.geom_contype[robot], mj.geom_conaffinity[robot]
    assert not ((ct[:, None] & ca[None, :]) | (ca[:, None] & ct[None, :])).any()  # no robot-robot pair collides


def test_sim2sim_self_collision_is_not_a_touchdown():
    """The env's collision set (default): the shipped D1 walks with full swings and no self-contact. The MJCF's
    (``collisions="mjcf"``): a leg pressed into the other one (hip roll -0.5 rad, both feet in the air) is a
    self-contact of a few hundred N, never a floor force on either foot."""
    import json

    from quietwalk_warp import robot
    from quietwalk_warp.eval.gait import swing_duration_s
    from quietwalk_warp.eval.sim2sim import CONTACT_THRESHOLD, MujocoG1, mujoco_rollout
    from quietwalk_warp.policies import load_policy

    pol = load_policy(MODELS / "d1_policy.pt")
    feet = mujoco_rollout(pol, np.array([1.2, 0.0, 0.0]), 60)
    contact = feet["grf_max"] > CONTACT_THRESHOLD  # (T, 1, 2)
    swings = [b - a for f in (0, 1) for a, b in _interior_runs(~contact[:, 0, f])]
    assert swings and min(swings) * feet["dt"] >= 0.25, swings  # was a 9-step (0.18 s) swing cut by a scuff
    assert float(swing_duration_s(contact, feet["dt"])[0]) >= 0.3
    assert not (feet["self_contact_n"] > 0).any()
    layout = json.loads((MODELS / "d1_policy.json").read_text())
    hip_roll = robot.JOINT_NAMES.index("left_hip_roll_joint")
    own = {}
    for collisions in ("mjcf", "feet"):
        sim = MujocoG1(layout, collisions=collisions)
        sim.d.qpos[2] += 0.3  # both feet 0.3 m above the floor
        sim.d.qpos[sim.qadr[hip_roll]] = -0.5  # the left leg swung into the right one
        sim.mj.mj_forward(sim.m, sim.d)
        floor, own[collisions] = sim.foot_forces()
        assert sim.lowest_foot_point() > 0.25 and not floor.any()
    assert own["mjcf"] > 100.0 and own["feet"] == 0.0  # the clash the env cannot see


def _interior_runs(mask):
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return [(a, b) for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)) if a > 0 and b < len(mask)]
