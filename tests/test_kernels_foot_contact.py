"""The feet's contact forces read from MuJoCo Warp's contact rows (kernels.foot_contact) vs Newton's contact sensor
and a NumPy reference; the env's two substep modes ("mujoco", "newton") step the same physics."""

import numpy as np
import pytest
import torch
import warp as wp
from conftest import DEVICES
from quietwalk_warp.envs.config import g1_flat
from quietwalk_warp.envs.g1 import G1Env
from quietwalk_warp.envs.sim import foot_geom_map
from quietwalk_warp.kernels.foot_contact import foot_contact_force_reference, launch_foot_contact_force


def _random_steps(env: G1Env, steps: int, amplitude: float = 0.3, seed: int = 0) -> list[dict]:
    gen = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(steps):
        actions = amplitude * (2.0 * torch.rand(env.num_envs, env.num_actions, generator=gen) - 1.0)
        env.step(actions.to(env.device))
        out.append({k: getattr(env, k).detach().cpu().clone()
                    for k in ("q", "qd", "base_pos", "grf_max", "grf_mean", "grf", "torque_mean", "sole_pos")})  # fmt: skip
    return out


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("footwear", ["barefoot", "sneaker"])
def test_foot_contact_force_matches_sensor(device, footwear):
    """After a step of the 'newton' mode, MuJoCo still holds the last substep's contacts: the kernel's per-foot
    vertical force equals the contact sensor's (which the step read from Newton's converted contacts)."""
    env = G1Env(g1_flat(num_envs=3, device=device, seed=2, substep_mode="newton", footwear=(footwear,)))
    _random_steps(env, 4)
    sim = env.sim
    d, m = sim.solver.mjw_data, sim.solver.mjw_model
    assert int(d.nacon.numpy()[0]) > 0
    geom_foot = foot_geom_map(sim.solver, sim.foot_body)  # (the 'newton' mode builds no map of its own)
    fz = wp.zeros((3, 2), dtype=float, device=device)
    launch_foot_contact_force(m, d, wp.array(geom_foot, dtype=int, device=device), fz)
    sensor = sim.sensor.total_force.numpy().reshape(3, 2, 3)[..., 2]
    assert sensor.sum(1).min() > 100.0  # every world stands on its feet
    np.testing.assert_allclose(fz.numpy(), sensor, rtol=1e-5, atol=1e-3)
    c = d.contact
    reference = foot_contact_force_reference(
        d.nacon.numpy()[0], c.geom.numpy(), c.worldid.numpy(), c.frame.numpy(), c.friction.numpy(), c.dim.numpy(),
        c.efc_address.numpy(), c.adhesion.numpy(), d.efc.force.numpy(), d.njmax, int(m.opt.cone) == 0, geom_foot, 3,
    )  # fmt: skip
    np.testing.assert_allclose(fz.numpy(), reference, rtol=1e-5, atol=1e-3)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("every_substep", [True, False])
def test_substep_modes_step_the_same_physics(device, every_substep):
    """'mujoco' (state pushed and pulled once per control step) and 'newton' (SolverMuJoCo.step every substep)
    agree to float32 rounding over 30 steps of random actions, GRF included (read every substep, or the last only)."""
    runs = [
        _random_steps(G1Env(g1_flat(num_envs=4, device=device, seed=1, substep_mode=mode,
                                    grf_every_substep=every_substep)), 30)  # fmt: skip
        for mode in ("newton", "mujoco")
    ]
    for step, (a, b) in enumerate(zip(*runs)):
        for key, tol in (("q", 1e-4), ("qd", 2e-3), ("base_pos", 1e-4), ("sole_pos", 1e-4), ("torque_mean", 5e-3),
                         ("grf_max", 0.05), ("grf_mean", 0.05), ("grf", 0.05)):  # fmt: skip
            err = float((a[key] - b[key]).abs().max())
            assert err < tol, f"step {step}: {key} differs by {err}"
    assert float(runs[1][-1]["grf_mean"].sum(1).mean()) > 100.0  # standing on the feet, not in the air


def test_substep_mode_validated():
    with pytest.raises(ValueError, match="substep_mode"):
        g1_flat(num_envs=2, device="cpu", substep_mode="direct").validate()
