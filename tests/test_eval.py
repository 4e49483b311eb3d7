"""The eval stage on the CPU: observers against hand-computed values, the suite's judgement (a recorded shuffle
fails), the rollout loop over mixed footwear/floors per world, the policy loader (the gait metric functions
themselves: tests/test_eval_gait.py)."""

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from quietwalk_warp.eval import gait
from quietwalk_warp.eval.observers import GaitObserver, LocomotionObserver, PredictorObserver, SubstepObserver
from quietwalk_warp.eval.rollout import RolloutRecorder, VelocityKick, rollout
from quietwalk_warp.eval.gait import GAIT_RANGES
from quietwalk_warp.eval.suite import judge_command

MODELS = Path(__file__).resolve().parents[1] / "quietwalk_warp" / "models"


def _gait_sequence(period_steps: int, swing_steps: int, clearance: float, steps: int = 200, dt: float = 0.01):
    """Two feet half a period apart: each swings ``swing_steps`` every ``period_steps`` with a sin-shaped lift."""
    contact = np.ones((steps, 1, 2), bool)
    height = np.zeros((steps, 1, 2))
    for f, offset in enumerate((0, period_steps // 2)):
        for start in range(offset + 5, steps - swing_steps - 1, period_steps):
            contact[start : start + swing_steps, 0, f] = False
            height[start : start + swing_steps, 0, f] = clearance * np.sin(np.pi * (np.arange(swing_steps) + 0.5)
                                                                           / swing_steps)  # fmt: skip
    return contact, height, dt


def _metrics_of(contact, height, dt, *, bw=400.0):
    t, n, _ = contact.shape
    grav = np.zeros((t, n, 3))
    grav[..., 2] = -1.0
    force = np.where(contact, 1.2 * bw, 0.0)
    g = gait.gait_metrics(contact, height, np.zeros((t, n, 2)), force, force, grav, dt, np.array([bw]),
                          leg_clearance=np.full((t, n, 2), 0.05))  # feet 5 cm clear of the other shank
    return {k: float(v[0]) for k, v in g.items()}


def test_a_recorded_shuffle_fails_and_a_walk_passes():
    good = {"command": [1.2, 0.0, 0.0], "mean_velocity_error_m_s": 0.03, "mean_yaw_rate_error_rad_s": 0.05,
            "fall_rate": 0.0}  # fmt: skip
    # the shipped D1's shuffle: 7.7 touchdowns per foot per second, 60 ms swings, 2 cm clearance (100 Hz record)
    shuffle = _metrics_of(*_gait_sequence(13, 6, 0.02, steps=400))
    assert shuffle["touchdowns_per_foot_per_s"] == pytest.approx(7.7, abs=0.25)  # (the record's ends: no onset)
    assert shuffle["swing_duration_s"] == pytest.approx(0.06)
    verdict = judge_command("forward_1.2", {**good, "gait": shuffle})
    assert not verdict["pass"] and verdict["lin_ok"]
    assert {"touchdowns_per_foot_per_s", "swing_duration_s", "swing_clearance_m"} <= set(verdict["gait_failed"])
    walk = _metrics_of(*_gait_sequence(80, 34, 0.09, steps=400))
    assert all(GAIT_RANGES[k][0] <= walk[k] <= GAIT_RANGES[k][1] for k in GAIT_RANGES), walk
    assert judge_command("forward_1.2", {**good, "gait": walk})["pass"]
    assert not judge_command("forward_1.2", {**good, "mean_velocity_error_m_s": 0.15, "gait": walk})["pass"]
    assert not judge_command("forward_1.2", {**good, "fall_rate": 0.05, "gait": walk})["pass"]
    assert not judge_command("forward_1.2", good)["pass"]  # gait not measured: no pass
    stand = {**good, "command": [0, 0, 0]}
    assert judge_command("stand", {**stand, "gait": {"touchdowns_per_foot_per_s": 0.0}})["pass"]
    stepping = {"touchdowns_per_foot_per_s": 1.2, "swing_clearance_m": 0.05}
    assert not judge_command("stand", {**stand, "gait": stepping})["pass"]
    chatter = {"touchdowns_per_foot_per_s": 0.7, "swing_clearance_m": 0.001}  # settling feet: contact flicker
    assert judge_command("stand", {**stand, "gait": chatter})["pass"]


class _ScriptedEnv:
    """Duck-typed env of 2 worlds whose per-step buffers follow a script (hand-computable observer values)."""

    def __init__(self):
        self.num_envs, self.device, self.dt, self.t = 2, torch.device("cpu"), 0.02, 0
        self.commands = torch.tensor([[1.0, 0.0, 0.0], [0.5, 0.0, 0.5]])
        self.base_ang_vel = torch.zeros(2, 3)
        self.projected_gravity = torch.tensor([[0.0, 0.0, -1.0]] * 2)
        self._set(0)

    def _set(self, t):
        self.base_lin_vel = torch.tensor([[0.8 + 0.1 * t, 0.0, 0.0], [0.5, 0.0, 0.0]])
        self.base_ang_vel = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, 0.25]])
        down = t % 2 == 1  # world 0's left foot lands every other step, world 1 stands
        self.contact = torch.tensor([[down, True], [True, True]])
        self.first_contact = torch.tensor([[float(down), 0.0], [0.0, 0.0]])
        self.grf_max = torch.tensor([[300.0 if down else 0.0, 200.0], [100.0, 100.0]])
        self.grf_mean = self.grf_max / 2
        self.sole_vel = torch.zeros(2, 2, 3)
        self.sole_vel[0, 0, 2] = -0.5 if not down else 0.0  # sinking at 0.5 m/s the step before touching down
        self.sole_pos = torch.zeros(2, 2, 3)
        self.grf = self.grf_max.clone()
        # the 500 Hz views (S = 2 substeps): world 0's left foot lands in the second substep of a touchdown step
        self.grf_substeps = torch.stack([self.grf_max * 0.25, self.grf_max], 1)  # (N, S, 2)
        self.sole_z_substeps = torch.full((2, 2, 2), 0.01 * t)
        self.q = torch.full((2, 29), float(t))
        self.body_poses = torch.zeros(2, 3, 7)
        self.body_poses[:, :, 0] = float(t)

    # the rest of the env's public API the recorder and the push read
    footwear, surface, body_names, foot_body_index = ["barefoot", "sneaker"], ["wood", "carpet"], ["a", "b", "c"], [1, 2]
    sim_dt, cfg = 0.01, SimpleNamespace(mjcf=None)
    world_mass_kg = torch.tensor([40.0, 20.0])
    base_quat = torch.tensor([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.5**0.5, 0.5**0.5]])  # yaw 0 and 90 deg (xyzw)

    def add_base_velocity(self, dv):
        self.kicked = dv.clone()

    def get_observations(self):
        return {"policy": torch.zeros(2, 4)}

    def step(self, actions):
        self.t += 1
        self._set(self.t)
        dones = torch.tensor([0, 1 if self.t == 3 else 0])  # world 1 falls at step 3 (index 2)
        return self.get_observations(), None, dones, {"time_outs": torch.zeros(2)}


def test_observers_on_a_scripted_rollout():
    env = _ScriptedEnv()
    loco = LocomotionObserver(settle_steps=1)
    pred = PredictorObserver(lambda e: e.grf_mean + torch.tensor([[10.0, -10.0], [0.0, 0.0]]), skip_steps=0)
    gait_obs = GaitObserver(settle_steps=0, body_weight_n=100.0)
    alive = rollout(env, lambda o: torch.zeros(2, 29), 4, [loco, pred, gait_obs])
    assert alive.tolist() == [True, False]
    r = loco.result()
    # world 0, scored steps 1..3 (t = 2, 3, 4): v = 1.0, 1.1, 1.2 against 1.0
    assert r["lin_vel_error_m_s"][0] == pytest.approx((0.0 + 0.1 + 0.2) / 3, abs=1e-6)
    assert r["achieved_velocity"][0][0] == pytest.approx(1.1, abs=1e-6)
    assert r["mean_velocity_error_m_s"][0] == pytest.approx(0.1, abs=1e-6)
    # world 1 scored at step 1 only (fell at step 2): yaw error |0.5 - 0.25|
    assert r["yaw_rate_error_rad_s"][1] == pytest.approx(0.25) and r["fell"].tolist() == [False, True]
    # touchdowns of world 0 at t = 1 (step 0: settling, not scored) and t = 3: landing force 300 N, touchdown speed
    # 0.5 m/s (the step before)
    assert r["touchdowns"][0] == 1 and r["landing_force_n"][0] == pytest.approx(300.0)
    assert r["touchdown_speed_m_s"][0] == pytest.approx(0.5)
    assert r["peak_grf_n"][0] == pytest.approx(300.0) and np.isnan(r["landing_force_n"][1])
    # mean GRF over scored steps and feet: world 0 (t = 2, 3, 4) feet [0, 150, 0] and [100] x 3 N -> (50 + 100) / 2;
    # world 1 at t = 2 only, [50, 50] N; its peak 100 N (t = 2)
    assert r["mean_grf_n"].tolist() == pytest.approx([75.0, 50.0]) and r["peak_grf_n"][1] == pytest.approx(100.0)
    p = pred.result()
    assert p["rmse_n"][0] == pytest.approx(10.0) and p["mae_n"][0] == pytest.approx(10.0)
    assert p["rmse_n"][1] == pytest.approx(0.0) and np.isnan(p["r2"][1])  # constant truth
    g = gait_obs.result()
    # world 0 (steps 0-3): left foot down at steps 0 and 2 (t = 1, 3), right always; world 1 scored before its fall
    assert g["duty_factor"][0] == pytest.approx(0.75) and g["touchdowns_per_foot_per_s"][0] == pytest.approx(
        1 / (2 * 3 * 0.02))  # one complete onset of the left foot in 3 step transitions, averaged over 2 feet
    assert g["duty_factor"][1] == pytest.approx(1.0) and g["touchdowns_per_foot_per_s"][1] == 0.0


def test_substeps_recorder_and_push_on_a_scripted_rollout():
    env = _ScriptedEnv()
    sub, rec = SubstepObserver(), RolloutRecorder(env)
    pred = PredictorObserver(lambda e: e.grf_mean + 1.0, skip_steps=0)
    rec.grf_provider = lambda e: pred.last  # as run_cells wires it: the predictor's own call, reused
    kick = VelocityKick(step=1, impulse_ns=20.0, worlds=torch.tensor([True, True]))
    rollout(env, lambda o: torch.zeros(2, 29), 4, [sub, pred, rec], events=[kick])
    r = sub.result()
    assert r["available"] and r["sim_dt"] == 0.01 and r["substep_grf"].shape == (4, 2, 2, 2)  # (T, N, foot, S)
    # world 0's left foot at t = 1 (step 0): substeps 75, 300 N; at t = 2: 0, 0; as one 500 Hz series
    np.testing.assert_allclose(r["substep_grf"][0, 0, 0], [75.0, 300.0])
    np.testing.assert_allclose(r["grf_500hz"][:4, 0, 0], [75.0, 300.0, 0.0, 0.0])
    np.testing.assert_allclose(r["substep_sole_z"][2, 1, 1], [0.03, 0.03])
    a = rec.arrays()
    np.testing.assert_allclose(a["grf_max"][:, 0, 0], [300.0, 0.0, 300.0, 0.0])
    np.testing.assert_allclose(a["joint_q"][:, 1, 0], [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(a["body_q"][:, 0, 2, 0], [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(a["grf_pred"][0], [[151.0, 101.0], [51.0, 51.0]])  # t = 1: grf_mean + 1 N
    meta = json.loads(str(a["meta"]))
    assert meta["footwear"] == ["barefoot", "sneaker"] and meta["sim_dt"] == 0.01 and meta["foot_body_index"] == [1, 2]
    # the push: 20 N s over 40 kg and 20 kg along each pelvis' +y (world +y at yaw 0, world -x at yaw 90 deg)
    torch.testing.assert_close(env.kicked, torch.tensor([[0.0, 0.5, 0.0], [-1.0, 0.0, 0.0]]), atol=1e-6, rtol=0)


def test_rollout_drives_mixed_footwear_and_floors_per_world():
    from quietwalk_warp.eval.cells import Cell, run_cells
    from quietwalk_warp.policies import load_policy

    pol = load_policy(MODELS / "d1_policy.pt")
    cells = [Cell("a", (1.0, 0.0, 0.0), "barefoot", "concrete"), Cell("b", (0.0, 0.3, 0.0), "sneaker", "carpet"),
             Cell("c", (1.0, 0.0, 0.0), "high_heel", "yoga_mat", latency_substeps=4, friction_scale=0.5)]
    seen = {}

    def check(env):
        seen["footwear"], seen["surface"] = list(env.footwear), list(env.surface)
        seen["commands"] = env.commands.tolist()
        seen["latency"] = env.domain_rand.action_latency.tolist()
        seen["friction"] = env.domain_rand.friction_scale.tolist()
        # the public views eval reads (envs.views), against the simulator they view
        b = len(env.body_names)
        assert env.body_poses.shape == (3, b, 7) and torch.equal(env.body_positions, env.body_poses[..., :3])
        assert [env.body_names[i] for i in env.foot_body_index] == ["left_ankle_roll_link", "right_ankle_roll_link"]
        np.testing.assert_allclose(env.world_mass_kg.numpy(), env.sim.world_mass, rtol=1e-6)
        assert env.world_mass_kg[2] > env.world_mass_kg[0] > 30  # a high heel weighs; the robot ~33 kg
        assert env.sim_dt * env.cfg.decimation == pytest.approx(env.dt)
        with pytest.raises(ValueError, match="shape"):
            env.add_base_velocity(torch.zeros(3, 2))

    run = run_cells(pol, cells, trials=1, seconds=0.2, settle_s=0.1, on_env=check, record=True)
    assert seen["footwear"] == ["barefoot", "sneaker", "high_heel"]
    assert seen["surface"] == ["concrete", "carpet", "yoga_mat"]
    np.testing.assert_allclose(seen["commands"], [[1.0, 0.0, 0.0], [0.0, 0.3, 0.0], [1.0, 0.0, 0.0]], atol=1e-7)
    assert seen["latency"] == [0, 0, 4] and seen["friction"] == pytest.approx([1.0, 1.0, 0.5])
    meta = json.loads(str(run.arrays["meta"]))
    assert meta["footwear"] == seen["footwear"] and run.arrays["grf_max"].shape == (10, 3, 2)
    assert set(run.stats()) == {"a", "b", "c"}


def test_a_barefoot_cell_stands_on_the_same_feet_beside_shoes_or_alone():
    """The 8-sphere feet every curriculum with shoes trains on, in every cell: a barefoot-only evaluation once took the
    menagerie's 4 spheres ("auto"), and its barefoot forces differed from the same cells' beside shod ones."""
    import dataclasses

    from quietwalk_warp.eval.cells import Cell, cell_foot_collision, env_config_for
    from quietwalk_warp.policies import env_config_from_layout, load_policy
    from quietwalk_warp.rl.export import policy_layout

    pol = load_policy(MODELS / "d1_policy.pt")  # an export that does not record its feet: "auto"
    alone = [Cell("a", (1.2, 0.0, 0.0), "barefoot", "concrete")]
    beside = alone + [Cell("b", (1.2, 0.0, 0.0), "sneaker", "concrete")]
    for cells in (alone, beside):
        assert env_config_for(pol, cells, trials=1, seconds=1.0, device="cpu", seed=0).foot_collision == "spheres"
    assert cell_foot_collision("spheres", ("barefoot",)) == "spheres"
    assert cell_foot_collision("menagerie", ("barefoot",)) == "menagerie"  # trained on them, and nothing is shod
    assert cell_foot_collision("menagerie", ("barefoot", "high_heel")) == "spheres"
    # an export records the feet it trained on, and the loader reads them back
    cfg = dataclasses.replace(pol.base_env, foot_collision="spheres")
    layout = policy_layout(cfg)
    assert layout["foot_collision"] == "spheres" and env_config_from_layout(layout).foot_collision == "spheres"
    layout.pop("foot_collision")
    assert env_config_from_layout(layout).foot_collision == "auto"


def test_terrain_protocol_is_one_rollout_with_a_tile_per_terrain():
    from quietwalk_warp.envs import surfaces
    from quietwalk_warp.eval.protocols import TERRAIN_SPEED, TERRAINS, run_terrain, terrain_strip
    from quietwalk_warp.policies import load_policy

    pol = load_policy(MODELS / "d1_policy.pt")
    stats, runs = run_terrain(pol, trials=2, seconds=0.2, settle_s=0.1, terrains=("grass", "cobblestone"),
                              footwear=("barefoot", "sneaker"), env_overrides={"terrain_width": 1.0})  # fmt: skip
    assert list(stats) == ["grass/barefoot", "grass/sneaker", "cobblestone/barefoot", "cobblestone/sneaker"]
    assert len(runs) == 1 and len({frozenset(m) for m in stats.values()}) == 1  # same metrics in every cell
    assert stats["grass/barefoot"]["fall_rate"] == {"mean": 0.0, "std": 0.0, "n": 2}
    cfg = runs[0].env_config
    assert tuple(cfg["terrain"]) == ("grass",) * 4 + ("cobblestone",) * 4 and tuple(cfg["surface"]) == ("flat",)
    assert tuple(cfg["footwear"]) == ("barefoot", "barefoot", "sneaker", "sneaker") * 2
    # the strip follows the rollout's length (0.2 s: 2.2 m), the override its width
    assert cfg["terrain_size"] == pytest.approx(2.2) and cfg["terrain_width"] == 1.0
    assert cfg["terrain_spawn_x"] == pytest.approx(-0.1)
    assert cfg["reset_height_margin"] == 0.0 and cfg["reset_ground_clearance"] > 0  # the reset lift takes the feet out
    # the default protocol's strips (no env built): the walk at the commanded speed ends 1 m before the +x edge
    for seconds in (0.2, 10.0):
        strip = terrain_strip(TERRAIN_SPEED, seconds)
        ncol = surfaces.terrain_grid_shape(TERRAINS, strip["terrain_size"], strip["terrain_width"])[1]
        ahead = 0.5 * (ncol - 1) * 0.01 - strip["terrain_spawn_x"]  # [m] spawn to the +x edge (1 cm cells)
        assert ahead >= TERRAIN_SPEED * seconds + 1.0 - 1e-9
        assert strip["terrain_spawn_x"] - surfaces.SPAWN_RADIUS >= -0.5 * strip["terrain_size"]  # disc on the strip
    assert terrain_strip(TERRAIN_SPEED, 10.0) == {"terrain_size": 12.0, "terrain_width": 3.0, "terrain_spawn_x": -5.0,
                                                  "reset_height_margin": 0.0}
    # host memory ~ cells: 5 M for 10 m squares, 1.8 M for 12 m x 3 m strips
    assert surfaces.terrain_grid_shape(TERRAINS, 10.0) == (5001, 1001)
    assert surfaces.terrain_grid_shape(TERRAINS, 12.0, 3.0) == (1501, 1201)


def test_policy_loader_kinds_and_layouts(tmp_path):
    from quietwalk_warp.policies import env_config_from_layout, load_policy

    ts = load_policy(MODELS / "d1_policy.pt")
    assert ts.kind == "torchscript" and ts.env_config().gait.enabled  # 98-entry frames: the gait clock closes each
    onnx = load_policy(MODELS / "d1_policy.onnx")
    x = torch.randn(3, 588)
    torch.testing.assert_close(onnx(x), ts(x), atol=1e-4, rtol=1e-4)
    with pytest.raises(ValueError, match="size 588"):
        ts(torch.randn(1, 10))
    layout = json.loads((MODELS / "d1_policy.json").read_text())
    # an export from before the clock (96-entry frames) runs with the clock off
    layout["obs"]["frame"] = [e for e in layout["obs"]["frame"] if e.get("name") != "gait_clock"]
    layout["obs"].update(frame_size=96, size=96 * 6)
    layout.pop("gait", None)
    assert not env_config_from_layout(layout).gait.enabled
    layout["obs"].update(frame_size=98, size=98 * 6)
    layout["obs"]["frame"].append({"name": "gait_clock", "size": 2, "unit": "sin, cos"})
    layout["gait"] = {"enabled": True, "period": 0.7}
    cfg = env_config_from_layout(layout)
    assert cfg.gait.enabled and cfg.gait.period == 0.7 and cfg.action_mode == "offset"
    layout["obs"].update(frame_size=97, size=97 * 6)
    with pytest.raises(ValueError, match="frame_size 97"):
        env_config_from_layout(layout)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a policy")
    with pytest.raises(ValueError, match="neither"):
        load_policy(junk)
    torch.save({"hello": torch.zeros(2)}, tmp_path / "foreign.pt")
    with pytest.raises(ValueError, match="not a TorchScript"):
        load_policy(tmp_path / "foreign.pt")
    with pytest.raises(FileNotFoundError):
        load_policy(tmp_path / "missing.pt")


def test_tables_and_figures_of_a_synthetic_result(tmp_path):
    """The report and figures on a hand-made result: mean ± std, a cell whose trials all fell (noise not scored,
    'fell' in the table and the heat map), the run's provenance on every CSV row."""
    import csv

    from quietwalk_warp.eval import figures
    from quietwalk_warp.eval.report import write_tables

    def cell(mnl, fell):
        s = lambda m, sd, n=2: {"mean": m, "std": sd, "n": n}  # noqa: E731
        noise = s(None, None, 0) if fell else s(mnl, 0.5)
        return {"mnl_dba": noise, "pnl_dba": noise if fell else s(mnl + 3, 0.4), "peak_grf_n": s(1234.5, 150.0),
                "landing_force_n": s(800.0, 20.0), "mean_velocity_error_m_s": s(0.05, 0.01),
                "fall_rate": s(1.0 if fell else 0.0, 0.0)}  # fmt: skip

    cells = {"barefoot/wood": cell(80.0, False), "barefoot/carpet": cell(70.0, False),
             "high_heel/wood": cell(0, True), "high_heel/carpet": cell(75.0, False)}  # fmt: skip
    pols = {n: {"cells": cells, "run": SimpleNamespace(env_config={"num_envs": 8}), "wall_s": 1.0, "path": f"{n}.pt",
                "kind": "torchscript", "alpha": a} for n, a in (("d1", 0.0), ("d2", 1e-6))}  # fmt: skip
    result = {"protocol": "paper", "policies": pols}
    config = {"trials": 2, "seconds": 4.0, "settle_s": 1.0, "seed": 0, "device": "cpu", "grf_model": None}
    paths = write_tables(result, tmp_path, config)
    rows = list(csv.DictReader(open(paths["csv"])))
    r = next(r for r in rows if r["policy"] == "d2" and r["cell"] == "barefoot/wood")
    assert float(r["mnl_dba_mean"]) == 80.0 and float(r["mnl_dba_std"]) == 0.5 and r["trials"] == "2"
    assert r["git"] and r["policy_path"] == "d2.pt" and float(r["alpha"]) == 1e-6
    md = paths["markdown"].read_text()
    assert "| d1 | barefoot/wood | 80 ± 0.5 | 83 ± 0.4 | 1234 ± 150 |" in md  # 1234, not 1.23e+03
    assert "| d1 | high_heel/wood | fell | fell |" in md and "GRF pred." not in md  # no predictor: no columns
    for f in (figures.noise_by_floor(result, tmp_path / "f6"), figures.noise_heatmaps(result, "d2", tmp_path / "f7"),
              figures.alpha_tradeoff(result, {"d1": 0.0, "d2": 1e-6}, tmp_path / "ta")):  # fmt: skip
        assert f[0].stat().st_size > 10_000 and f[1].suffix == ".svg"


def test_robustness_cells_need_a_walk_not_just_no_falls():
    """Marching in place under a 1.0 m/s command (the 482-iteration D1: 0.14 m/s, no falls) fails every robustness
    cell; walking within 0.15 m/s without a fall passes; a fall fails however well it tracked."""
    from quietwalk_warp.eval.suite import judge_robustness

    march = {"fall_rate": 0.0, "mean_velocity_error_m_s": 0.86}
    walk = {"fall_rate": 0.0, "mean_velocity_error_m_s": 0.05}
    fell = {"fall_rate": 0.25, "mean_velocity_error_m_s": 0.05}
    for cell in ("robust/friction_0.4x", "robust/payload_+5kg", "robust/push_100N_0.2s", "robust/latency_40ms"):
        assert not judge_robustness(cell, march)["pass"]
        assert judge_robustness(cell, walk)["pass"]
        assert not judge_robustness(cell, fell)["pass"]
    assert not judge_robustness("robust/friction_0.4x", {"fall_rate": 0.0, "mean_velocity_error_m_s": None})["pass"]


def test_gait_failures_are_described_with_values_and_ranges():
    from quietwalk_warp.eval.gait import GAIT_RANGES, STANDING_MAX_TOUCHDOWNS
    from quietwalk_warp.eval.suite import describe_gait_failures

    stand = {"gait": {"touchdowns_per_foot_per_s": 1.19}, "judged": {"gait_failed": ["no_stepping"]}}
    assert describe_gait_failures(stand) == f"steps while standing (1.19 touchdowns/foot/s > {STANDING_MAX_TOUCHDOWNS:g})"
    name = next(iter(GAIT_RANGES))
    lo, hi = GAIT_RANGES[name]
    walk = {"gait": {name: hi * 2}, "judged": {"gait_failed": [name]}}
    assert describe_gait_failures(walk) == f"{name} {hi * 2:.3g} outside {lo:g}-{hi:g}"
    assert describe_gait_failures({"gait": {}, "judged": {"gait_failed": []}}) == ""
