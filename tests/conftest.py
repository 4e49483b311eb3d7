"""Shared test setup: the devices to run on, the ``gpu`` and ``slow`` markers, the standing-env fixture and a
reference for the feet's lowest collision point.

* ``DEVICES``: "cpu", plus "cuda:0" where a CUDA device exists; parametrise device tests over it.
* ``@pytest.mark.gpu``: the test needs a CUDA device and is skipped (with the reason) where there is none; no
  ``skipif`` of its own is needed.
* ``@pytest.mark.slow``: builds a G1 env or runs a command end to end (``-m "not slow"`` for a quick pass).
"""

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


def cuda_available() -> bool:
    import warp as wp

    return wp.get_cuda_device_count() > 0


CUDA_AVAILABLE = cuda_available()
DEVICES = ["cpu"] + (["cuda:0"] if CUDA_AVAILABLE else [])


def pytest_xdist_auto_num_workers(config):
    """``-n auto`` (pyproject's addopts): one worker per core, at most 4. The suite is mostly single-threaded Python
    and Warp CPU kernels, so two workers on the 2-core CI box nearly halve its wall time; each worker imports torch
    and Warp and builds its own session fixtures (~2 GB), hence the cap. ``-n 0`` runs in one process."""
    return max(1, min(4, os.cpu_count() or 1))


def pytest_collection_modifyitems(config, items):
    """Skip ``gpu``-marked tests without a CUDA device; mark the tests that use an env fixture ``slow``."""
    skip_gpu = pytest.mark.skip(reason="needs a CUDA device (gpu marker)")
    for item in items:
        if "gpu" in item.keywords and not CUDA_AVAILABLE:
            item.add_marker(skip_gpu)
        if "stand_env" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def g1_mjcf():
    from quietwalk_warp.robot import g1_mjcf_path

    return g1_mjcf_path()


@pytest.fixture(scope="session", params=DEVICES)
def stand_env(request):
    """4 standing worlds (``g1_stand``) on each device, built once per session; call ``env.reset()`` first."""
    from quietwalk_warp.envs.config import g1_stand
    from quietwalk_warp.envs.g1 import G1Env

    return G1Env(g1_stand(num_envs=4, device=request.param))


@pytest.fixture(scope="module")
def one_torch_thread():
    """One intra-op torch thread for a module (``pytestmark = pytest.mark.usefixtures("one_torch_thread")``): on the
    shared 2-core CI box, oversubscribed OpenMP threads slow the GRF tests' small ops ~10x."""
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def lowest_foot_points(env):
    """(N,) [m] world z of each world's lowest foot collision point (sphere centre z - radius over both feet), from
    the env's body poses and the model's foot spheres (numpy, independent of ``envs.reset_lift``)."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    s = env.sim
    xform, scale, body_q = s.model.shape_transform.numpy(), s.model.shape_scale.numpy(), env.body_poses.cpu().numpy()
    out = np.full(env.num_envs, np.inf)
    for w in range(env.num_envs):
        for f, b in enumerate(s.foot_body):
            shapes = s.foot_shapes[w, f]
            centres = Rotation.from_quat(body_q[w, b, 3:]).apply(xform[shapes, :3]) + body_q[w, b, :3]
            out[w] = min(out[w], float((centres[:, 2] - scale[shapes, 0]).min()))
    return out
