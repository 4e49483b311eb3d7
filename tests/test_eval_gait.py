"""Gait metrics against hand-computed values on synthetic contact sequences; a shuffle fails the gait judge."""

import numpy as np
import pytest

from quietwalk_warp.eval import gait

DT = 0.02


def _walk(seconds=4.0, period=0.8, stance=0.55, height=0.08, worlds=1):
    """A scripted walk: each foot in stance for ``stance`` of the period, the right half a period behind; the sole
    rises as height * sin(pi s) in swing; the step-mean force is 1.2 body weights in single stance."""
    t = np.arange(int(round(seconds / DT))) * DT
    phase = np.stack([(t / period) % 1.0, (t / period + 0.5) % 1.0], axis=1)
    contact = phase < stance
    s = np.clip((phase - stance) / (1 - stance), 0, 1)
    z = np.where(contact, 0.0, height * np.sin(np.pi * s))
    rep = lambda a: np.repeat(a[:, None], worlds, axis=1)  # noqa: E731
    return rep(contact), rep(z)


def test_walk_metrics_match_the_schedule():
    contact, z = _walk()
    td = gait.touchdowns_per_foot_per_s(contact, DT)
    # 4 s of a 0.8 s stride: 5 touchdowns per foot less the edges cut by the window
    assert 1.0 <= td[0] <= 1.25
    swing = gait.swing_duration_s(contact, DT)
    assert swing[0] == pytest.approx(0.45 * 0.8, abs=DT)
    assert gait.swing_clearance_m(contact, z, DT)[0] == pytest.approx(0.08, abs=0.005)
    assert gait.duty_factor(contact)[0] == pytest.approx(0.55, abs=0.02)
    assert gait.double_support_share(contact)[0] == pytest.approx(0.10, abs=0.04)  # 20 ms grid


def test_slip_and_peak_force_per_step():
    contact, _ = _walk()
    speed = np.where(contact, 0.1, 2.0)  # 0.1 m/s while on the ground, fast in swing (not slip)
    slip = gait.foot_slip_m_per_step(contact, speed, DT)
    assert slip[0] == pytest.approx(0.1 * 0.55 * 0.8, abs=0.1 * DT)
    force = np.where(contact, 420.0, 0.0)
    force[10, 0, 0] = 700.0  # one stance peaks higher: the median over steps ignores it
    assert gait.peak_grf_per_step(contact, force, DT, np.array([350.0]))[0] == pytest.approx(1.2)


def test_torso_tilt_from_gravity():
    g = np.zeros((50, 1, 3))
    g[..., 0], g[..., 2] = np.sin(0.1), -np.cos(0.1)  # pitched by 0.1 rad
    pitch, roll = gait.torso_tilt_rms_rad(g)
    assert pitch[0] == pytest.approx(0.1) and roll[0] == pytest.approx(0.0, abs=1e-9)


def test_a_shuffle_fails_and_a_walk_passes():
    contact, z = _walk()
    speed = np.zeros_like(z)
    g = np.tile([0.0, 0.0, -1.0], (contact.shape[0], 1, 1))
    force = np.where(contact, 420.0, 0.0)
    walk = gait.summarize(gait.gait_metrics(contact, z, speed, force, force, g, DT, 350.0))
    assert gait.judge_gait(walk, standing=False)["pass"], walk
    # the shuffle: 7.7 touchdowns per foot per second, 60 ms swings, 2 cm clearance
    sc, sz = _walk(period=1 / 7.7, stance=1 - 0.06 * 7.7, height=0.02)
    shuffle = gait.summarize(gait.gait_metrics(sc, sz, np.zeros_like(sz), np.where(sc, 420.0, 0), np.where(sc, 420.0, 0),
                                               g[: len(sc)], DT, 350.0))  # fmt: skip
    verdict = gait.judge_gait(shuffle, standing=False)
    assert not verdict["pass"]
    assert not verdict["checks"]["touchdowns_per_foot_per_s"] and not verdict["checks"]["swing_clearance_m"]


def test_a_walk_with_swing_taps_fails_on_taps():
    """Round 1 of D2: each swing foot touched the floor for a step or two after toe-off. The walk's own steps are
    no taps; one 20 ms touch in every swing makes a third of the stances taps."""
    contact, z = _walk()
    assert gait.tap_share(contact, DT)[0] == 0.0
    tapped = contact.copy()
    for f in range(2):
        for a, b in gait._runs(~contact[:, 0, f]):
            tapped[a + 3, 0, f] = True  # one control step on the floor early in every swing
    share = gait.tap_share(tapped, DT)[0]
    assert 0.3 < share < 0.6
    g = np.tile([0.0, 0.0, -1.0], (contact.shape[0], 1, 1))
    force = np.where(tapped, 420.0, 0.0)
    verdict = gait.judge_gait(gait.summarize(gait.gait_metrics(tapped, z, np.zeros_like(z), force, force, g, DT, 350.0)),
                              standing=False)  # fmt: skip
    assert not verdict["pass"] and not verdict["checks"]["tap_share"]
    assert np.isnan(gait.tap_share(np.ones((20, 1, 2), bool), DT)).all()  # no complete stance: not measured


def test_standing_judge():
    still = np.ones((100, 1, 2), bool)
    m = gait.summarize({"touchdowns_per_foot_per_s": gait.touchdowns_per_foot_per_s(still, DT)})
    assert gait.judge_gait(m, standing=True)["pass"]
    contact, _ = _walk()
    m = gait.summarize({"touchdowns_per_foot_per_s": gait.touchdowns_per_foot_per_s(contact, DT)})
    assert not gait.judge_gait(m, standing=True)["pass"]


def test_windows_without_complete_steps_give_nan():
    contact = np.ones((20, 2, 2), bool)
    assert np.isnan(gait.swing_duration_s(contact, DT)).all()


def test_leg_clearance_min_is_over_complete_swings_and_judged_where_measured():
    """The minimum foot-to-other-shank distance over the steps of complete swings (stance steps and swings cut by the
    window's edges left out); >= 0 passes, a foot inside the other shank fails; a summary without it (results from
    before the metric) is judged on the rest."""
    contact, z = _walk()
    swing = np.zeros_like(contact)
    for f in range(2):
        for a, b in gait._runs(~contact[:, 0, f]):
            swing[a:b, 0, f] = True
    assert (~contact & ~swing).any()  # the window cuts a swing: its steps are not scored, as stance steps are not
    clearance = np.where(swing, 0.10, -0.05)
    (a, b), f = gait._runs(~contact[:, 0, 1])[1], 1
    clearance[a + 4, 0, f] = 0.012  # mid-swing of the right foot's second complete swing
    assert gait.leg_clearance_min_m(contact, clearance)[0] == pytest.approx(0.012)
    assert np.isnan(gait.leg_clearance_min_m(np.ones((20, 1, 2), bool), np.zeros((20, 1, 2)))).all()
    g = np.tile([0.0, 0.0, -1.0], (contact.shape[0], 1, 1))
    force = np.where(contact, 420.0, 0.0)
    args = (contact, z, np.zeros_like(z), force, force, g, DT, 350.0)
    clear = gait.summarize(gait.gait_metrics(*args, leg_clearance=clearance))
    assert clear["leg_clearance_min_m"] == pytest.approx(0.012) and gait.judge_gait(clear, standing=False)["pass"]
    clearance[a + 5, 0, f] = -0.004  # 4 mm into the other shank
    clash = gait.summarize(gait.gait_metrics(*args, leg_clearance=clearance))
    verdict = gait.judge_gait(clash, standing=False)
    assert not verdict["pass"] and [k for k, ok in verdict["checks"].items() if not ok] == ["leg_clearance_min_m"]
    old = gait.summarize(gait.gait_metrics(*args))  # not measured: not judged
    assert "leg_clearance_min_m" not in old and gait.judge_gait(old, standing=False)["pass"]
    assert gait.judge_gait({**old, "leg_clearance_min_m": None}, standing=False)["pass"]
    assert "leg_clearance_min_m" in gait.GAIT_RANGES and gait.GAIT_RANGES["leg_clearance_min_m"][0] == 0.0
