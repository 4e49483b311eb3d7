"""D2 from its alpha sweep by the stated rule, and the critic-exploitation check, on synthetic evaluations and
training histories (no env: the numbers are made up to sit on each side of every condition)."""

import json

import numpy as np
import pytest

from quietwalk_warp.eval.d2 import (
    MAX_RMSE_RATIO,
    closed_loop_check,
    critic_exploitation,
    heldout_rmse_of_model,
    load_history,  # fmt: skip
    pick_d2,
    sweep_markdown,
)

FLOORS = ("concrete", "carpet", "wood", "yoga_mat")
WALK = {"touchdowns_per_foot_per_s": 1.3, "swing_duration_s": 0.35, "swing_clearance_m": 0.08, "duty_factor": 0.6,
        "foot_slip_m_per_step": 0.01, "torso_tilt_rms_rad": 0.03, "peak_grf_bw": 1.3, "tap_share": 0.0}  # fmt: skip
SHUFFLE = {"touchdowns_per_foot_per_s": 7.7, "swing_duration_s": 0.062, "swing_clearance_m": 0.02}


def _stats(values: dict) -> dict:
    return {k: {"mean": v, "std": 0.0, "n": 5} for k, v in values.items()}


def _policy(peak_bw, vel_err, *, falls=0.0, mnl=60.0, rmse=None, gait=None, shod_peak=9.9):
    cell = {**WALK, **(gait or {}), "peak_grf_max_bw": peak_bw, "mean_velocity_error_m_s": vel_err,
            "fall_rate": falls, "mnl_dba": mnl, "landing_force_n": 400 * peak_bw}  # fmt: skip
    if rmse is not None:
        cell["grf_pred_rmse_n"] = rmse
    cells = {f"barefoot/{f}": _stats(cell) for f in FLOORS}
    # a shod cell that would change every mean: the barefoot judgement must not read it
    cells["high_heel/concrete"] = _stats({**cell, "peak_grf_max_bw": shod_peak, "mean_velocity_error_m_s": 1.0})
    return {"cells": cells, "path": "x.pt", "kind": "checkpoint"}


def _sweep():
    return {"protocol": "paper", "policies": {
        "d1": _policy(2.8, 0.050),
        "d2_a3e-6": _policy(2.4, 0.052),  # -14 %, eligible
        "d2_a1e-5": _policy(1.9, 0.054),  # -32 %, eligible: the largest eligible reduction
        "d2_a3e-5": _policy(1.5, 0.070),  # -46 % but 1.4 x D1's velocity error
        "d2_a1e-4": _policy(1.2, 0.050, gait=SHUFFLE),  # a quiet shuffle does not count
        "d2_falls": _policy(1.4, 0.050, falls=0.2),
    }}  # fmt: skip


ALPHAS = {"d2_a3e-6": 3e-6, "d2_a1e-5": 1e-5, "d2_a3e-5": 3e-5, "d2_a1e-4": 1e-4, "d2_falls": 2e-5}


def test_pick_takes_the_largest_reduction_that_keeps_tracking_falls_and_gait():
    pick = pick_d2(_sweep(), d1="d1", alphas=ALPHAS)
    assert pick["picked"] == "d2_a1e-5" and pick["picked_alpha"] == 1e-5
    c = pick["candidates"]
    assert c["d2_a1e-5"]["impact_reduction"] == pytest.approx(1 - 1.9 / 2.8)
    assert c["d2_a3e-6"]["eligible"] and c["d2_a3e-6"]["why_not"] == []
    assert not c["d2_a3e-5"]["eligible"] and "velocity error 1.40 x" in c["d2_a3e-5"]["why_not"][0]
    assert not c["d2_a1e-4"]["eligible"] and "touchdowns_per_foot_per_s" in c["d2_a1e-4"]["why_not"][0]
    assert len(c["d2_a1e-4"]["gait_failed"]) == 3 * len(FLOORS)  # cadence, swing and clearance on every floor
    assert not c["d2_falls"]["eligible"] and "fall rate" in c["d2_falls"]["why_not"][0]
    assert pick["d1"]["impact"] == pytest.approx(2.8)  # the high-heel cell was not averaged in
    table = sweep_markdown(pick)
    assert "**D2**" in table and table.index("d2_a3e-6") < table.index("d2_a1e-5") < table.index("d2_a3e-5")


def test_pick_breaks_ties_to_the_smaller_alpha_and_can_pick_nothing():
    sweep = _sweep()
    sweep["policies"]["twin"] = sweep["policies"]["d2_a1e-5"]
    assert pick_d2(sweep, d1="d1", alphas={"twin": 2e-5, "d2_a1e-5": 1e-5})["picked"] == "d2_a1e-5"
    assert pick_d2(sweep, d1="d1", alphas={"d2_a3e-5": 3e-5, "d2_a1e-4": 1e-4})["picked"] is None
    sweep["policies"]["louder"] = _policy(3.0, 0.05)
    pick = pick_d2(sweep, d1="d1", alphas={"louder": 1e-6})
    assert pick["picked"] is None and "not quieter" in pick["candidates"]["louder"]["why_not"][0]
    # on the noise measure the reduction is in dB
    sweep["policies"]["hushed"] = _policy(2.8, 0.05, mnl=52.5)
    pick = pick_d2(sweep, d1="d1", alphas={"hushed": 1e-5}, metric="mnl_dba")
    assert pick["candidates"]["hushed"]["impact_reduction"] == pytest.approx(7.5) and pick["picked"] == "hushed"
    with pytest.raises(ValueError, match="not in the evaluation"):
        pick_d2(sweep, d1="d0", alphas={"hushed": 1e-5})
    with pytest.raises(ValueError, match="no sneaker cells"):
        pick_d2(sweep, d1="d1", alphas={"hushed": 1e-5}, footwear="sneaker")


def test_each_sweep_policy_is_set_against_each_control():
    from quietwalk_warp.eval.d2 import against_controls, controls_markdown

    sweep = _sweep()
    sweep["policies"]["d1c"] = _policy(2.5, 0.060)  # D1 trained further: louder than d2_a1e-5, tracks worse
    sweep["policies"]["cv"] = _policy(1.7, 0.030)  # the contact-velocity control: quieter and tracks better
    pick = pick_d2(sweep, d1="d1", alphas=ALPHAS)
    compared = against_controls(sweep, pick, ["d1c", "cv"])
    v = compared["d1c"]["vs"]["d2_a1e-5"]
    assert v["impact_reduction"] == pytest.approx(1 - 1.9 / 2.5) and v["tracking_ratio"] == pytest.approx(0.054 / 0.060)
    assert v["quieter_at_equal_tracking"]
    w = compared["cv"]["vs"]["d2_a1e-5"]
    assert w["impact_reduction"] < 0 and w["tracking_ratio"] > 1 and not w["quieter_at_equal_tracking"]
    assert compared["cv"]["row"]["impact"] == pytest.approx(1.7)
    table = controls_markdown(pick, compared)
    assert "vs d1c" in table and "vs cv" in table and table.count("(quieter, tracks as well)") >= 1


def test_pick_command_prints_the_pick_and_draws_the_tradeoff(tmp_path, capsys):
    from quietwalk_warp.cli import main

    path = tmp_path / "paper.json"
    path.write_text(json.dumps(_sweep()))
    sweep = [f"{n}={a}" for n, a in ALPHAS.items()]
    assert main(["d2", "pick", str(path), "--d1", "d1", "--sweep", *sweep, "--json", "-",
                 "--figure", str(tmp_path / "tradeoff")]) == 0  # fmt: skip
    out = capsys.readouterr()
    report = json.loads(out.out)
    assert report["picked"] == "d2_a1e-5" and "**D2**" in out.err
    assert (tmp_path / "tradeoff.png").stat().st_size > 1000
    assert main(["d2", "pick", str(path), "--d1", "d1", "--sweep", "d2_a1e-5"]) == 2
    assert "NAME=ALPHA" in capsys.readouterr().err
    # the controls drawn beside the sweep; a control the evaluation lacks is named in a one-line error
    result = _sweep()
    result["policies"]["cv"] = _policy(2.0, 0.03)
    path.write_text(json.dumps(result))
    assert main(["d2", "pick", str(path), "--d1", "d1", "--sweep", *sweep, "--controls", "cv", "--figure",
                 str(tmp_path / "with_controls")]) == 0  # fmt: skip
    assert (tmp_path / "with_controls.png").stat().st_size > 1000 and (tmp_path / "with_controls.svg").exists()
    capsys.readouterr()
    assert main(["d2", "pick", str(path), "--d1", "d1", "--sweep", *sweep, "--controls", "d3", "--figure",
                 str(tmp_path / "bad")]) == 2  # fmt: skip
    assert "no policy 'd3'" in capsys.readouterr().err


def test_pick_over_seeds_pools_the_evaluations_and_needs_a_reduction_in_each(tmp_path, capsys):
    from quietwalk_warp.cli import main
    from quietwalk_warp.eval.d2 import pool_evaluations

    seed0, seed1 = _sweep(), _sweep()
    # the same policies under another seed: D1 reads lower and d2_a1e-5 higher, so d2_a1e-5 is louder than D1 there
    seed1["policies"]["d1"] = _policy(2.0, 0.050)
    seed1["policies"]["d2_a1e-5"] = _policy(2.1, 0.054)
    pooled = pool_evaluations([seed0, seed1])
    cell = pooled["policies"]["d1"]["cells"]["barefoot/concrete"]["peak_grf_max_bw"]
    assert cell["mean"] == pytest.approx(2.4) and cell["std"] == pytest.approx(0.4) and cell["n"] == 10
    pick = pick_d2([seed0, seed1], d1="d1", alphas=ALPHAS)
    c = pick["candidates"]["d2_a1e-5"]
    assert c["impact"] == pytest.approx(2.0) and c["reduction_per_evaluation"] == pytest.approx([1 - 1.9 / 2.8, -0.05])
    assert not c["eligible"] and "in every evaluation" in c["why_not"][0] and "-5.0" in c["why_not"][0]
    # d2_a3e-6 (2.4 under both seeds) is quieter than D1 under the first, louder under the second: no D2
    assert pick["picked"] is None and pick["evaluations"] == 2
    assert pick_d2([seed0], d1="d1", alphas=ALPHAS)["picked"] == "d2_a1e-5"  # one evaluation: as before
    assert "| 16.7 (32.1 / -5.0) |" in sweep_markdown(pick)  # the mean reduction, each seed's beside it
    # on the command line: several files are pooled; evaluations of other policies or cells are refused in one line
    paths = [tmp_path / "s0.json", tmp_path / "s1.json"]
    for path, result in zip(paths, (seed0, seed1)):
        path.write_text(json.dumps(result))
    assert main(["d2", "pick", *map(str, paths), "--d1", "d1", "--sweep", "d2_a1e-5=1e-5", "--json", "-"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["picked"] is None and report["evaluation_files"] == [str(p) for p in paths]
    seed1["policies"].pop("d2_falls")
    with pytest.raises(ValueError, match="policies .* differ"):
        pool_evaluations([seed0, seed1])
    seed1["policies"]["d2_falls"] = seed0["policies"]["d2_falls"]
    del seed1["policies"]["d1"]["cells"]["barefoot/wood"]
    with pytest.raises(ValueError, match="cell 'barefoot/wood' is missing"):
        pool_evaluations([seed0, seed1])


def _rows(pred, true, start=100):
    return [{"iteration": start + 100 * i, "impact_f2_reward": p, "impact_f2_true_mean": t}
            for i, (p, t) in enumerate(zip(pred, true))]  # fmt: skip


def test_critic_exploitation_flags_a_predicted_fall_the_truth_does_not_follow():
    honest = critic_exploitation(_rows([6e5, 5.5e5, 5e5, 4.5e5, 4.2e5], [6.2e5, 5.7e5, 5.2e5, 4.7e5, 4.4e5]))
    assert honest["applicable"] and not honest["flagged"] and honest["predicted_change"] < -0.25
    fooled = critic_exploitation(_rows([6e5, 5.5e5, 5e5, 4.5e5, 4.2e5], [6.2e5, 6.2e5, 6.1e5, 6.1e5, 6.0e5]))
    assert fooled["flagged"] and "exploits" in fooled["why"] and fooled["ratio_late"] < fooled["ratio_early"]
    assert "over-read" not in fooled["why"]  # it ends under-reading (0.7x)
    # a critic that over-read at first and the policy found where it reads right: flagged, and told apart
    unread = critic_exploitation(_rows([9e5, 6.3e5], [6e5, 6e5]))
    assert unread["flagged"] and "over-read" in unread["why"] and unread["ratio_late"] == pytest.approx(1.05)
    assert "exploration noise" not in unread["why"]  # the rows hold no action std
    rows = _rows([9e5, 6.3e5], [6e5, 6e5])
    for r, std in zip(rows, (0.5, 0.4)):
        r["action_std"] = std
    noisy = critic_exploitation(rows)
    assert noisy["flagged"] and "action std fell 0.50 -> 0.40" in noisy["why"] and "--action-std" in noisy["why"]
    rising = critic_exploitation(_rows([6e5, 4e5], [6e5, 7e5]))
    assert rising["flagged"] and "rose" in rising["why"] and rising["window"] == 1
    flat = critic_exploitation(_rows([6e5, 5.8e5], [6e5, 6.5e5]))
    assert not flat["flagged"] and "nothing to exploit" in flat["why"]
    # no impact term (D1-continued, the contact-velocity control): nothing to judge
    none = critic_exploitation(_rows([0.0, 0.0, 0.0], [6e5, 5e5, 4e5]))
    assert not none["applicable"] and not none["flagged"]
    mixed = critic_exploitation([{"iteration": 1, "mean_reward": 3.0}] + _rows([6e5, 4e5], [6e5, 6e5]))
    assert mixed["rows_used"] == 2 and mixed["flagged"]
    # a peak head is judged against the true peak where the history logs it: here the step mean fell with the
    # prediction but the peak did not
    rows = [{**r, "impact_f2_true_peak": tp} for r, tp in zip(_rows([6e5, 3e5], [3e5, 1.5e5]), [9e5, 9e5])]
    peak = critic_exploitation(rows)
    assert peak["truth"] == "impact_f2_true_peak" and peak["flagged"] and peak["true_change"] == 0.0
    assert critic_exploitation(_rows([6e5, 3e5], [3e5, 1.5e5]))["truth"] == "impact_f2_true_mean"
    # the like-for-like truth (a step-mean critic's step mean) wins where logged: the mean fell with the prediction
    like = [{**r, "impact_f2_true_like": r["impact_f2_true_mean"]} for r in rows]
    judged = critic_exploitation(like)
    assert judged["truth"] == "impact_f2_true_like" and not judged["flagged"]
    assert critic_exploitation(rows, truth="impact_f2_true_mean")["truth"] == "impact_f2_true_mean"
    with pytest.raises(ValueError, match="truth"):
        critic_exploitation(rows, truth="grf")


def test_closed_loop_rmse_against_held_out(tmp_path):
    result = {"protocol": "paper", "policies": {"d1": _policy(2.8, 0.05, rmse=17.0), "d2": _policy(1.9, 0.05, rmse=30.0),
                                                "d2b": _policy(1.9, 0.05, rmse=20.0), "nogrf": _policy(1.9, 0.05)}}
    bad = closed_loop_check(result, "d2", reference="d1")
    assert bad["ratio"] == pytest.approx(30 / 17) and not bad["pass"] and bad["max_ratio"] == MAX_RMSE_RATIO
    assert closed_loop_check(result, "d2b", reference="d1")["pass"]
    given = closed_loop_check(result, "d2b", heldout_rmse=10.0)
    assert given["ratio"] == pytest.approx(2.0) and not given["pass"] and given["heldout_source"] == "given"
    with pytest.raises(ValueError, match="--grf-model"):
        closed_loop_check(result, "nogrf", reference="d1")
    from quietwalk_warp.models import MODELS

    assert 5.0 < heldout_rmse_of_model(MODELS / "grf_pinn_c1.json") < 40.0


def test_critic_command_reads_a_shipped_history_and_an_evaluation(tmp_path, capsys):
    from quietwalk_warp.cli import main

    meta = {"task": "g1-quiet", "training_history": _rows([6e5, 4e5], [6e5, 6.1e5])}
    (tmp_path / "d2_policy.json").write_text(json.dumps(meta))
    result = {"protocol": "paper", "policies": {"d1": _policy(2.8, 0.05, rmse=17.0), "d2": _policy(1.9, 0.05, rmse=20.0)}}
    (tmp_path / "paper.json").write_text(json.dumps(result))
    assert main(["d2", "critic", "--history", str(tmp_path / "d2_policy.json"), "--eval", str(tmp_path / "paper.json"),
                 "--policy", "d2", "--reference", "d1", "--json", "-"]) == 0  # fmt: skip
    report = json.loads(capsys.readouterr().out)
    assert report["exploitation"]["flagged"] and report["exploitation"]["task"] == "g1-quiet"
    assert report["closed_loop"]["pass"] and report["closed_loop"]["heldout_source"] == "d1's rollouts"
    rows, task = load_history(tmp_path / "d2_policy.json")
    assert task == "g1-quiet" and len(rows) == 2


def test_onset_table_bins_touchdowns_by_their_first_contact_substep():
    from quietwalk_warp.eval.critic import onset_table

    pred = [100.0, 300.0, 200.0, 50.0, 400.0]
    true = [120.0, 500.0, 260.0, 0.0, 380.0]
    phase = [1, 1, 1, 0, 2]  # two touchdowns at substep 3, one at 7; a swing and a stance step left out
    onset = [3, 3, 7, -1, 0]
    t = onset_table(pred, true, phase, onset)
    assert set(t) == {"3", "7"}
    assert t["3"] == {"n": 2, "true_n": 310.0, "pred_n": 200.0, "bias_n": -110.0}
    assert t["7"] == {"n": 1, "true_n": 260.0, "pred_n": 200.0, "bias_n": -60.0}
    from quietwalk_warp.eval.critic import phase_markdown, phase_table

    table = {**phase_table(pred, true, phase), "touchdown_by_onset_substep": t}
    text = phase_markdown({"d2": table}).splitlines()
    assert "|---|---|---|---|---|---|" in text and "| d2 | 3 | 2 | 310 | 200 | -110 |" in text


def test_phase_table_bins_by_contact_phase_against_hand_computed_values():
    from quietwalk_warp.eval.critic import phase_table

    # two swing steps (truth 0, critic 10 / 30), one touchdown (800 vs 400), one stance (300 vs 300)
    pred, true, phase = [10.0, 30.0, 400.0, 300.0], [0.0, 0.0, 800.0, 300.0], [0, 0, 1, 2]
    t = phase_table(pred, true, phase)
    assert t["swing"]["share"] == 0.5 and t["swing"]["bias_n"] == 20.0 and t["swing"]["rmse_n"] == pytest.approx(22.4, abs=0.1)
    assert t["touchdown"]["bias_n"] == -400.0 and t["stance"]["rmse_n"] == 0.0
    # the touchdown holds 800^2 / (800^2 + 300^2) of the true squares but 400^2 / (10^2+30^2+400^2+300^2) predicted
    assert t["touchdown"]["true_f2_share"] == pytest.approx(640000 / 730000, abs=1e-4)
    assert t["touchdown"]["pred_f2_share"] == pytest.approx(160000 / 251000, abs=1e-4)
    assert t["all"]["share"] == 1.0
    with pytest.raises(ValueError, match="phase_table"):
        phase_table([1.0], [1.0, 2.0], [0])


def test_phases_command_scores_the_shipped_critic_on_a_short_rollout(tmp_path, capsys):
    from quietwalk_warp.cli import main
    from quietwalk_warp.models import MODELS

    out = tmp_path / "phases.json"
    assert main(["d2", "phases", str(MODELS / "d1_policy.pt"), "--grf-model", "c1_imu", "--floors", "concrete", "--trials", "1",
                 "--seconds", "1.5", "--settle", "0.5", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    table = report["phases"]["d1_policy"]
    assert report["truth"] == "peak" and table["all"]["share"] == 1.0
    # a walk at 1.2 m/s: both feet spend time in stance and in swing, and stance carries most of the true squares
    assert table["stance"]["share"] > 0.2 and table["swing"]["share"] > 0.1
    assert table["stance"]["true_f2_share"] > 0.5 and table["swing"]["true_n"] < 5.0
    assert sum(report["landing_substep_histogram"]["d1_policy"]) >= 1  # a landing in the scored second
    # the touchdown steps binned by the substep their contact begins in: 0-9 at 500 Hz / 50 Hz, each a touchdown
    by_onset = table["touchdown_by_onset_substep"]
    assert by_onset and all(0 <= int(k) < 10 and r["n"] >= 1 for k, r in by_onset.items())
    assert sum(r["n"] for r in by_onset.values()) <= round(table["touchdown"]["share"] * 2 * 50) + 1
    # over the touchdown step and the next, each force is the max of the two: never below the touchdown step's own
    two = table["touchdown_two_steps"]
    assert two["n"] >= 1 and two["true_n"] >= table["touchdown"]["true_n"] - 1e-6
    assert two["pred_n"] >= table["touchdown"]["pred_n"] - 1e-6
    assert 0.5 < report["landing_impulse_per_speed"]["d1_policy"]["median_kg"] < 20.0
    assert main(["d2", "phases", str(MODELS / "d1_policy.pt"), "--grf-model", "c1_imu", "--seconds", "1", "--settle", "1"]) == 2


def test_phases_scores_the_floored_critic_that_a_grf_imu_floor_run_trains_against(tmp_path):
    from quietwalk_warp.cli import main
    from quietwalk_warp.models import MODELS

    base = ["d2", "phases", str(MODELS / "d1_policy.pt"), "--grf-model", "c1_imu", "--floors", "concrete", "--trials",
            "1", "--seconds", "1.5", "--settle", "0.5", "--output", "mean"]  # fmt: skip
    tables = {}
    for name, extra in (("raw", []), ("floored", ["--imu-floor"])):
        assert main([*base, *extra, "--json", str(tmp_path / f"{name}.json")]) == 0
        tables[name] = json.loads((tmp_path / f"{name}.json").read_text())["phases"]["d1_policy"]
    # the same rollout (same seed): the floor only ever raises the critic's forces, and the truth is untouched
    assert tables["floored"]["all"]["pred_n"] >= tables["raw"]["all"]["pred_n"] - 1e-6
    assert tables["floored"]["all"]["true_n"] == pytest.approx(tables["raw"]["all"]["true_n"])
    # the peak head floored: each foot at least the floored step mean, so never below the raw peak
    for name, extra in (("peak", []), ("peak_floored", ["--imu-floor"])):
        assert main([*base[:-2], "--output", "peak", *extra, "--json", str(tmp_path / f"{name}.json")]) == 0
        tables[name] = json.loads((tmp_path / f"{name}.json").read_text())["phases"]["d1_policy"]
    assert tables["peak_floored"]["all"]["pred_n"] >= tables["peak"]["all"]["pred_n"] - 1e-6
    assert tables["peak_floored"]["all"]["pred_n"] >= tables["floored"]["all"]["pred_n"] - 1e-6


def test_landing_substeps_counts_landings_after_a_swing_by_their_substep():
    from quietwalk_warp.eval.critic import landing_substeps

    g = np.zeros((12, 1, 2, 10))  # 12 control steps of 10 substeps, one world
    g[5, 0, 0, 7:] = 500.0  # left foot lands at substep 7 of step 5 (50 substeps of swing before)
    g[6:, 0, 0, :] = 400.0
    g[8, 0, 1, 2] = 80.0  # right foot: a landing at substep 2 of step 8
    g[8, 0, 1, 4] = 90.0  # and a flicker 2 substeps later: not a landing (no swing before it)
    assert landing_substeps(g).tolist() == [0, 0, 1, 0, 0, 0, 0, 1, 0, 0]
    with pytest.raises(ValueError, match="substep_grf"):
        landing_substeps(np.zeros((3, 2, 10)))


def test_landing_impulse_per_speed_is_the_struck_mass_of_a_rigid_collision():
    from quietwalk_warp.eval.critic import landing_impulse_per_speed

    dt, g = 0.002, np.zeros((12, 1, 2, 10))
    z = np.full_like(g, 0.05)
    # left foot: falls at 1 m/s (2 mm per substep) onto the floor at substep 7 of step 5, then 3 substeps of
    # 500 / 250 / 250 N: 2 N s / 1 m/s = 2 kg
    t = np.arange(120) * dt
    z[:, 0, 0, :] = np.clip(1.0 * (t[57] - t), 0.0, 0.05).reshape(12, 10)  # the floor at substep 57
    flat = np.zeros(120)
    flat[57:60] = [500.0, 250.0, 250.0]
    flat[60:] = 300.0
    g[:, 0, 0, :] = flat.reshape(12, 10)
    m = landing_impulse_per_speed(g, z, dt)
    assert m.shape == (1,) and m[0] == pytest.approx(2.0, rel=1e-6)
    # the same force set down slowly (0.01 m/s): not a strike, left out
    z[:, 0, 0, :] = np.clip(0.01 * (t[57] - t), 0.0, 0.05).reshape(12, 10)
    assert landing_impulse_per_speed(g, z, dt).shape == (0,)
    with pytest.raises(ValueError, match="equal shapes"):
        landing_impulse_per_speed(g, z[:6], dt)


def test_pick_over_training_seeds_needs_every_seed_and_ships_the_one_nearest_the_mean(tmp_path, capsys):
    from quietwalk_warp.cli import main
    from quietwalk_warp.eval.d2 import recipes_markdown

    sweep = _sweep()
    # d2_a1e-5 under two more training seeds: -29 % and -18 % (mean of the three -26.2 %: seed 2 is nearest);
    # d2_a3e-6's second seed is louder than D1, so that recipe fails though its first seed alone passes
    sweep["policies"]["d2_a1e-5_s2"] = _policy(2.0, 0.053)
    sweep["policies"]["d2_a1e-5_s3"] = _policy(2.3, 0.055)
    sweep["policies"]["d2_a3e-6_s2"] = _policy(2.9, 0.050)
    alphas = {**ALPHAS, "d2_a1e-5_s2": 1e-5, "d2_a1e-5_s3": 1e-5, "d2_a3e-6_s2": 3e-6}
    recipes = {"a1e-5": ["d2_a1e-5", "d2_a1e-5_s2", "d2_a1e-5_s3"], "a3e-6": ["d2_a3e-6", "d2_a3e-6_s2"]}
    pick = pick_d2(sweep, d1="d1", alphas=alphas, recipes=recipes)
    g = pick["recipes"]["a1e-5"]
    assert g["impact_reduction"] == pytest.approx(np.mean([1 - 1.9 / 2.8, 1 - 2.0 / 2.8, 1 - 2.3 / 2.8]))
    assert g["eligible"] and g["representative"] == "d2_a1e-5_s2" and g["tracking_ratio"] == pytest.approx(1.1)
    bad = pick["recipes"]["a3e-6"]
    assert not bad["eligible"] and bad["why_not"] == ["d2_a3e-6_s2: not quieter than D1 (peak_grf_max_bw)"]
    assert pick["picked_recipe"] == "a1e-5" and pick["picked"] == "d2_a1e-5_s2" and pick["picked_alpha"] == 1e-5
    assert pick["recipes"]["d2_a3e-5"]["members"] == ["d2_a3e-5"]  # a policy in no recipe: a recipe of one
    assert "**D2: d2_a1e-5_s2**" in recipes_markdown(pick)
    # one seed of a recipe past the tracking limit fails the whole recipe
    sweep["policies"]["d2_a1e-5_s3"] = _policy(2.3, 0.060)
    pick = pick_d2(sweep, d1="d1", alphas=alphas, recipes=recipes)
    assert not pick["recipes"]["a1e-5"]["eligible"] and pick["picked"] is None
    for bad_recipes, match in (({"x": ["nope"]}, "not a sweep policy"), ({"x": ["d2_a3e-6", "d2_a1e-5"]}, "alphas"),
                               ({"x": ["d2_a3e-6"], "y": ["d2_a3e-6"]}, "in recipe")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            pick_d2(sweep, d1="d1", alphas=alphas, recipes=bad_recipes)
    path = tmp_path / "e.json"
    path.write_text(json.dumps(sweep))
    args = ["d2", "pick", str(path), "--d1", "d1", "--sweep", *(f"{k}={v}" for k, v in alphas.items())]
    assert main([*args, "--recipe", "a3e-6=d2_a3e-6,d2_a3e-6_s2", "--json", "-"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["picked_recipe"] == "d2_a1e-5" and out["picked"] == "d2_a1e-5"
    assert main([*args, "--recipe", "a3e-6"]) == 2
    assert "expected NAME=POLICY,POLICY" in capsys.readouterr().err
