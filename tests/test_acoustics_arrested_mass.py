"""The mass a touchdown's collision arrests, read off its 500 Hz window, and the noise measure that hears it.

Drop tests in MuJoCo (the simulator's contact model, with the env's floor presets at the env's 2 ms substep): a rigid
body's arrested mass is its mass; a foot carrying a body through a spring leg brings the foot plus a share of the body
that grows with the leg's stiffness.
"""

import mujoco
import numpy as np
import pytest

from envs.surfaces import SURFACES, contact_solref
from quietwalk_warp.acoustics.measure import NoiseConfig, measure_rollout
from quietwalk_warp.acoustics.synthetic import synthetic_rollout
from quietwalk_warp.acoustics.windows import TouchdownWindows, touchdown_windows

SIM_DT = 0.002
SUBSTEPS = 10


def _drop(surface: str, height_m: float, foot_kg: float, body_kg: float = 0.0, leg_n_per_m: float = 0.0) -> float:
    """Arrested mass [kg] of a 20 x 8 cm foot box (plus, if ``body_kg``, a body on a vertical spring leg) dropped
    ``height_m`` onto ``surface``, from the windows built out of its substep force and sole height."""
    ref = contact_solref(SURFACES[surface], foot_kg + body_kg)
    imp = " ".join(str(v) for v in SURFACES[surface].solimp)
    body = ""
    if body_kg:
        damping = np.sqrt(leg_n_per_m * body_kg)  # half critical
        body = (f'<body pos="0 0 0.3"><joint type="slide" axis="0 0 1" stiffness="{leg_n_per_m}" damping="{damping}"/>'
                f'<geom type="sphere" size="0.05" mass="{body_kg}" contype="0" conaffinity="0"/></body>')
    xml = (f'<mujoco><option timestep="{SIM_DT}"/><worldbody><geom type="plane" size="2 2 .1"/>'
           f'<body pos="0 0 {0.02 + height_m}"><joint type="slide" axis="0 0 1"/>'
           f'<geom type="box" size="0.1 0.04 0.02" mass="{foot_kg}" solref="{ref[0]} {ref[1]}" solimp="{imp}" '
           f'priority="1"/>{body}</body></worldbody></mujoco>')  # fmt: skip
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    steps = 15
    grf = np.zeros((steps, 1, 2, SUBSTEPS))
    sole_z = np.zeros_like(grf)
    wrench = np.zeros(6)
    for k in range(steps):
        for s in range(SUBSTEPS):
            mujoco.mj_step(model, data)
            fz = 0.0
            for i in range(data.ncon):
                mujoco.mj_contactForce(model, data, i, wrench)
                fz += wrench[0]
            grf[k, 0, :, s] = fz
            sole_z[k, 0, :, s] = height_m + data.qpos[0]
    td = touchdown_windows(grf, sole_z, grf.max(-1) > 1.0)
    windows = TouchdownWindows(td["td_index"], td["td_grf"], td["td_sole_z"], SIM_DT)
    assert len(windows) >= 2 and windows.index[0, 0] == windows.index[1, 0]  # the landing, seen by both "feet"
    return float(windows.arrested_mass_kg(np.arange(1))[0])  # (a hard floor may bounce it: later rows)


@pytest.mark.parametrize("surface", ["concrete", "wood", "carpet", "yoga_mat", "flat"])
def test_a_rigid_body_dropped_shows_its_own_mass(surface):
    for mass in (0.5, 1.5, 6.0):
        for height in (0.01, 0.02, 0.04):
            assert _drop(surface, height, mass) == pytest.approx(mass, rel=2e-3), (mass, height)


@pytest.mark.parametrize("surface", ["concrete", "carpet"])
def test_a_stiffer_leg_lands_with_more_of_the_body(surface):
    foot, body = 0.7, 15.0
    masses = [_drop(surface, 0.02, foot, body, k) for k in (1e2, 1e3, 1e4, 1e5, 1e6)]
    assert foot <= masses[0] < 1.3 * foot  # a slack leg: little more than the foot
    assert np.all(np.diff(masses) > 0.1), masses
    assert masses[-1] < foot + body


def test_a_window_without_a_strike_has_no_arrested_mass():
    g = np.zeros((1, 30))
    g[0, 12:] = 300.0
    still = TouchdownWindows(np.array([[5, 0, 0]]), g, np.zeros((1, 30)), SIM_DT)  # set down, not struck
    assert np.isnan(still.arrested_mass_kg(np.arange(1))[0])


def test_the_measure_hears_a_lighter_landing_at_the_same_speed():
    """Same striking speeds, one landing arresting 2 kg and one 10 kg: with the measured mass the lighter one reads
    quieter (PNL and MNL) and the report gives each mass; with ``impact_mass='fixed'`` both read the same."""
    v = [0.6, 0.9]
    light = synthetic_rollout(2, 3.0, touchdown_speed_mps=v, seed=7, windows=True, impact_mass_kg=2.0)
    heavy = synthetic_rollout(2, 3.0, touchdown_speed_mps=v, seed=7, windows=True, impact_mass_kg=10.0)
    a, b = measure_rollout(light), measure_rollout(heavy)
    assert np.all(a.pnl_db < b.pnl_db - 1.0) and np.all(a.mnl_db < b.mnl_db - 1.0)
    m_light = a.diagnostics["impact_mass_kg_percentiles_5_50_95"][1]
    m_heavy = b.diagnostics["impact_mass_kg_percentiles_5_50_95"][1]
    assert m_light == pytest.approx(2.0, rel=0.3) and m_heavy == pytest.approx(10.0, rel=0.3)
    fixed = NoiseConfig(impact_mass="fixed")
    fa, fb = measure_rollout(light, fixed), measure_rollout(heavy, fixed)
    np.testing.assert_allclose(fa.pnl_db, fb.pnl_db, atol=1.0)
    assert fa.diagnostics["impact_mass_kg_percentiles_5_50_95"][1] == pytest.approx(1.5)
    with pytest.raises(ValueError, match="impact_mass must be"):
        NoiseConfig(impact_mass="guess")
