"""Touchdown detection, the contact oscillator, materials and pulse synthesis."""

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from quietwalk_warp.acoustics import FOOTWEAR, SURFACES, get_footwear, get_surface, synthetic_rollout
from quietwalk_warp.acoustics.impacts import contact_stack, detect_touchdowns, impact_pulses, oscillator_pulse
from quietwalk_warp.acoustics.materials import Layer, series_stiffness
from quietwalk_warp.acoustics.radiation import microphone_distances
from quietwalk_warp.acoustics.synthesis import half_sine_samples


def _detect(arrays, **kw):
    meta = json.loads(str(arrays["meta"]))
    return detect_touchdowns(arrays["contact"], arrays["grf_mean"], arrays["foot_pos"], arrays["foot_vel"],
                             meta["dt"], **kw)  # fmt: skip


def test_touchdowns_of_a_synthetic_walk():
    period, v = 0.8, np.array([0.3, 0.5, 0.7])
    arrays = synthetic_rollout(3, 4.0, gait_period_s=period, touchdown_speed_mps=v, seed=5)
    td = _detect(arrays)
    # Expected instants: phase t / period + phase0 + foot / 2 crosses an integer (phase0 from the same seed).
    phase0 = np.random.default_rng(5).uniform(0.0, 1.0, 3)
    for w in range(3):
        for f in range(2):
            c = np.arange(-1, 8)
            t_true = (c - phase0[w] - 0.5 * f) * period
            t_true = t_true[(t_true > 0.02) & (t_true <= 4.0 - 0.02)]
            got = td.time_s[(td.world == w) & (td.foot == f)]
            assert got.shape == t_true.shape
            assert np.allclose(got, t_true, atol=2e-3)  # sub-step estimate, not just the 20 ms step
    assert np.all(np.diff(td.time_s[td.world == 0]) > 0)  # sorted by world, then time
    for w in range(3):
        assert np.allclose(td.speed_mps[td.world == w], v[w], rtol=0.05)
    assert td.counts().sum() == len(td)


def test_touchdown_impulse_is_the_grf_integral_over_the_onset():
    arrays = synthetic_rollout(2, 3.0, seed=2, touchdown_speed_mps=0.4)
    td = _detect(arrays, onset_s=0.02)
    # Reference: integrate the generator's own GRF at 0.1 ms resolution over [t_td, t_td + 20 ms].
    body_w, impact = 33.34 * 9.81, 10.0 * 0.4 / (0.008 * np.e)
    s = np.linspace(0.0, 0.02, 2001)
    us = s / (0.6 * 0.8)
    f = 0.5 * body_w * (1.15 * np.sin(np.pi * us) - 0.2 * np.sin(3 * np.pi * us)) + impact * s / 0.008 * np.exp(
        1 - s / 0.008
    )
    ref = np.trapezoid(np.maximum(f, 0.0), s)
    assert np.allclose(td.impulse_ns, ref, rtol=0.08)
    longer = _detect(arrays, onset_s=0.05)
    assert np.all(longer.impulse_ns >= td.impulse_ns)  # equal only where the rollout ends within the onset
    assert np.mean(longer.impulse_ns > td.impulse_ns) > 0.8


def test_standing_start_is_not_a_touchdown_and_bad_inputs_raise():
    arrays = synthetic_rollout(1, 1.0)
    contact = np.ones_like(arrays["contact"])
    td = detect_touchdowns(contact, arrays["grf_mean"] + 100, arrays["foot_pos"], arrays["foot_vel"], 0.02)
    assert len(td) == 0
    bad = arrays["grf_mean"].copy()
    bad[7, 0, 1] = np.nan
    with pytest.raises(ValueError, match=r"NaN.*\(7, 0, 1\)"):
        detect_touchdowns(arrays["contact"], bad, arrays["foot_pos"], arrays["foot_vel"], 0.02)
    with pytest.raises(ValueError, match="point up"):
        detect_touchdowns(arrays["contact"], -arrays["grf_mean"], arrays["foot_pos"], arrays["foot_vel"], 0.02)
    with pytest.raises(ValueError, match="shape"):
        detect_touchdowns(arrays["contact"], arrays["grf_mean"][:-1], arrays["foot_pos"], arrays["foot_vel"], 0.02)
    with pytest.raises(ValueError, match="empty"):
        detect_touchdowns(np.zeros((0, 1, 2), bool), np.zeros((0, 1, 2)), np.zeros((0, 1, 2, 3)),
                          np.zeros((0, 1, 2, 3)), 0.02)  # fmt: skip
    with pytest.raises(ValueError, match="dt"):
        detect_touchdowns(arrays["contact"], arrays["grf_mean"], arrays["foot_pos"], arrays["foot_vel"], 0.0)


@pytest.mark.parametrize("zeta", [0.0, 0.1, 0.5, 0.99, 1.0, 1.5, 4.0])
def test_oscillator_pulse_matches_the_ode(zeta):
    k, m, v = 2.0e6, 1.8, 0.5
    wn = np.sqrt(k / m)
    tau, peak, impulse, e = oscillator_pulse(k, zeta, m, v)

    def rhs(_, y):  # y = (F, F', integral of F)
        return [y[1], -2 * zeta * wn * y[1] - wn**2 * y[0], y[0]]

    end = lambda t, y: y[0]  # noqa: E731  (the floor cannot pull: contact ends when F returns to 0)
    end.terminal, end.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 200.0 / wn), [0.0, k * v, 0.0], events=end, rtol=1e-10, atol=1e-12, max_step=0.01 / wn)
    assert np.isclose(peak, sol.y[0].max(), rtol=1e-3)
    assert np.isclose(impulse, sol.y[2, -1], rtol=2e-3)
    assert np.isclose(tau, np.pi * impulse / (2 * peak))
    if zeta == 0.0:
        assert np.isclose(tau, np.pi * np.sqrt(m / k)) and np.isclose(peak, v * np.sqrt(k * m))


def test_plate_dashpot_limit_and_continuity():
    # A stiff contact on a light plate: F^ -> Z v with zeta = sqrt(k m) / (2 Z).
    m, v, z_plate, k = 1.8, 0.4, 500.0, 1e9
    _, peak, impulse, _ = oscillator_pulse(k, np.sqrt(k * m) / (2 * z_plate), m, v)
    assert np.isclose(peak, z_plate * v, rtol=0.02) and np.isclose(impulse, m * v)
    a = oscillator_pulse(1e6, 1 - 1e-7, 2.0, 0.5)
    b = oscillator_pulse(1e6, 1 + 1e-7, 2.0, 0.5)
    assert np.allclose(a[:3], b[:3], rtol=1e-5)


def test_half_sine_samples_are_area_exact():
    for tau in (3.3e-5, 1e-4, 1.234e-3, 7.77e-3):
        x = half_sine_samples(tau, 96000.0)
        assert np.isclose(x.sum() / 96000.0, 1.0, rtol=1e-12) and np.all(x >= 0)
    with pytest.raises(ValueError):
        half_sine_samples(0.0, 96000.0)


def test_contact_stacks_from_materials():
    # Springs in series: the EVA midsole dominates the sneaker; a soft floor layer lowers every stack.
    sneaker = get_footwear("sneaker")
    eva = sneaker.layers[0].stiffness(sneaker.contact_area_m2, sneaker.contact_perimeter_m)
    assert 0.9 * eva < contact_stack(sneaker, get_surface("concrete")).stiffness < eva
    for fw in FOOTWEAR.values():
        hard = contact_stack(fw, get_surface("concrete")).stiffness
        for soft in ("carpet", "yoga_mat"):
            assert contact_stack(fw, get_surface(soft)).stiffness < 0.5 * hard
    assert np.isclose(series_stiffness([(1e6, 0.0), (1e6, 0.0)])[0], 5e5)
    k, eta = series_stiffness([(1e6, 0.2), (1e9, 0.0)])
    assert np.isclose(k, 1e6, rtol=2e-3) and np.isclose(eta, 0.2, rtol=5e-3)
    # Bonded rubber is stiffer than its plain E A / h (shape factor); foams are not.
    rubber = Layer("r", 5.5e6, 0.004, 0.1, shape_coefficient=0.53)
    assert rubber.stiffness(30e-4, 0.22) > 5 * 5.5e6 * 30e-4 / 0.004
    assert get_footwear("sneaker").layers[0].stiffness(30e-4, 0.22) == pytest.approx(2.75e6 * 30e-4 / 0.025)
    with pytest.raises(ValueError, match="unknown footwear 'clogs'.*barefoot"):
        get_footwear("clogs")
    with pytest.raises(ValueError, match="unknown surface 'ice'.*concrete"):
        get_surface("ice")
    with pytest.raises(ValueError, match="thickness_m"):
        Layer("bad", 1e6, -0.01, 0.1)


def test_bottoming_out_splits_the_impulse_into_a_hard_pulse():
    arrays = synthetic_rollout(2, 2.0, touchdown_speed_mps=[0.2, 0.7])
    td = _detect(arrays)
    dist = microphone_distances(td.foot, td.foot_xy, mic_height_m=0.15, mic_offset_m=0.05)
    heel, mat = get_footwear("high_heel"), get_surface("yoga_mat")
    p = impact_pulses(td, [heel, heel], [mat, mat], effective_mass_kg=1.5, mic_distance_m=dist)
    hard = p.bottoming
    assert not np.any(hard & (p.world == 0))  # slow landing: the mat holds
    assert np.any(hard & (p.world == 1))  # fast landing: the heel goes through
    assert np.all(p.tau_s[hard] < 0.2 * np.median(p.tau_s[~hard & (p.world == 1)]))
    total = np.zeros(len(td))
    np.add.at(total, p.touchdown, p.impulse_ns)
    assert np.allclose(total, td.impulse_ns)  # impulse mode: the GRF impulse is conserved across the split
    assert set(SURFACES) == {"concrete", "wood", "carpet", "yoga_mat"}
