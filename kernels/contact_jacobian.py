"""Vertical contact Jacobian J_n ∈ R^{2×29} of the G1's sole centres, from proprioception alone.

Row i is d(height of foot i's sole centre)/dq over the actuated joints, "vertical" being the up direction the pelvis
IMU sees: up = −projected_gravity (unit gravity in the pelvis frame, negated). With the fixed-base position Jacobian
J_p,i(q) of sole centre i in the pelvis frame,

    J_n,i = upᵀ J_p,i(q),   column k (chain hinge k, unit axis a_k through o_k) = upᵀ (a_k × (p_i − o_k)),

nonzero only on that leg's joint columns. ``sole_height`` = upᵀ p_i [m] (pelvis origin to sole centre, negative when
standing) is a free by-product. One Warp thread per (world, foot), float32.

The chains (per foot: parent→body offsets, hinge axes and anchors, actuated-joint index, sole point) come from the
caller, e.g. ``quietwalk_warp.robot.foot_chains()``; this module imports neither envs nor mujoco.

References: :func:`sole_positions_reference` / :func:`contact_jacobian_reference` (NumPy float64 forward kinematics
and central finite differences) and :func:`contact_jacobian_torch` (plain torch, analytic).
"""

import numpy as np
import torch
import warp as wp
from quietwalk_warp.kernels._torch import check_tensor, launch, warp_arg

__all__ = [
    "ContactJacobian",
    "contact_jacobian_reference",
    "contact_jacobian_torch",
    "foot_wrench_jacobian_torch",
    "sole_positions_reference",
]

NUM_FEET = 2
MAX_CHAIN_LENGTH = 8
"""Most hinges per leg chain (the G1 has 6)."""
_ChainVectors = wp.types.matrix(shape=(MAX_CHAIN_LENGTH, 3), dtype=float)


@wp.func
def _hinge(axis: wp.vec3, anchor: wp.vec3, angle: float):
    """Rotation by ``angle`` about ``axis`` through ``anchor`` (both in the body frame)."""
    rot = wp.quat_from_axis_angle(axis, angle)
    return wp.transform(anchor - wp.quat_rotate(rot, anchor), rot)


@wp.struct
class LegChains:
    """Both legs' kinematic chains on the device (from :class:`ContactJacobian`'s chain description): per foot and
    chain body k the parent->body transform, the hinge axis and anchor (body frame), the actuated joint's index, and
    per foot the sole point (foot frame)."""

    body_tf: wp.array2d(dtype=wp.transform)
    joint_axis: wp.array2d(dtype=wp.vec3)
    joint_anchor: wp.array2d(dtype=wp.vec3)
    joint_index: wp.array2d(dtype=int)
    sole_point: wp.array(dtype=wp.vec3)


@wp.func
def chain_walk(
    foot: int,
    q: wp.array(dtype=float),
    q_start: int,
    chains: LegChains,
):
    """Forward kinematics of one leg chain in the pelvis frame: the hinge axes a_k and anchors o_k (rows of two
    (MAX_CHAIN_LENGTH, 3) matrices, the first chain-length rows used) and the sole point p [m]."""
    axes = _ChainVectors()
    anchors = _ChainVectors()
    tf = wp.transform_identity()
    for k in range(chains.body_tf.shape[1]):
        axis, anchor = chains.joint_axis[foot, k], chains.joint_anchor[foot, k]
        tf = tf * chains.body_tf[foot, k]
        anchors[k] = wp.transform_point(tf, anchor)
        axes[k] = wp.transform_vector(tf, axis)
        tf = tf * _hinge(axis, anchor, q[q_start + chains.joint_index[foot, k]])
    return axes, anchors, wp.transform_point(tf, chains.sole_point[foot])


@wp.func
def _sole_row(
    world: int,
    foot: int,
    q: wp.array(dtype=float),
    q_start: int,
    up: wp.vec3,
    chains: LegChains,
    J: wp.array3d(dtype=float),
    sole_height: wp.array2d(dtype=float),
):
    axes, anchors, p = chain_walk(foot, q, q_start, chains)
    for c in range(J.shape[2]):
        J[world, foot, c] = 0.0
    for k in range(chains.body_tf.shape[1]):
        J[world, foot, chains.joint_index[foot, k]] = wp.dot(up, wp.cross(axes[k], p - anchors[k]))
    if sole_height:
        sole_height[world, foot] = wp.dot(up, p)


@wp.kernel(enable_backward=False)
def _from_proprio_kernel(
    q: wp.array(dtype=float),
    num_joints: int,
    projected_gravity: wp.array(dtype=wp.vec3),
    chains: LegChains,
    J: wp.array3d(dtype=float),
    sole_height: wp.array2d(dtype=float),
):
    world, foot = wp.tid()
    up = -wp.normalize(projected_gravity[world])
    _sole_row(world, foot, q, world * num_joints, up, chains, J, sole_height)


@wp.kernel(enable_backward=False)
def _from_state_kernel(
    joint_q: wp.array(dtype=float),
    coords_per_world: int,
    chains: LegChains,
    J: wp.array3d(dtype=float),
    sole_height: wp.array2d(dtype=float),
):
    world, foot = wp.tid()
    s = world * coords_per_world
    pelvis_rot = wp.normalize(wp.quat(joint_q[s + 3], joint_q[s + 4], joint_q[s + 5], joint_q[s + 6]))  # xyzw
    up = wp.quat_rotate_inv(pelvis_rot, wp.vec3(0.0, 0.0, 1.0))  # = −(gravity (0, 0, −1) in the pelvis frame)
    _sole_row(world, foot, joint_q, s + 7, up, chains, J, sole_height)


def _chain_arrays(chains, num_joints: int) -> dict[str, np.ndarray]:
    """Validate the chain description (FootChains-like object) and return float64/int64 arrays."""
    names = ("body_pos", "body_quat", "joint_axis", "joint_pos", "joint_index", "sole_point")
    missing = [n for n in names if not hasattr(chains, n)]
    if missing:
        raise TypeError(f"chains: expected a FootChains-like object, missing attributes {missing}")
    out = {n: np.asarray(getattr(chains, n)) for n in names}
    length = out["body_pos"].shape[1] if out["body_pos"].ndim == 3 else -1
    if length > MAX_CHAIN_LENGTH:
        raise ValueError(f"chains.body_pos: at most {MAX_CHAIN_LENGTH} hinges per chain, got {length}")
    expected = {
        "body_pos": (NUM_FEET, length, 3), "body_quat": (NUM_FEET, length, 4), "joint_axis": (NUM_FEET, length, 3),
        "joint_pos": (NUM_FEET, length, 3), "joint_index": (NUM_FEET, length), "sole_point": (NUM_FEET, 3),
    }  # fmt: skip
    for n, shape in expected.items():
        if length < 1 or out[n].shape != shape:
            raise ValueError(f"chains.{n}: expected shape {shape}, got {out[n].shape}")
    index = out["joint_index"]
    if not np.issubdtype(index.dtype, np.integer) or index.min() < 0 or index.max() >= num_joints:
        raise ValueError(f"chains.joint_index: expected integers in [0, {num_joints}), got {index.tolist()}")
    if len(np.unique(index)) != index.size:
        raise ValueError("chains.joint_index: each actuated joint may appear in one chain only")
    for n in ("body_quat", "joint_axis"):
        norm = np.linalg.norm(out[n], axis=-1)
        if np.any(np.abs(norm - 1.0) > 1e-6):
            raise ValueError(f"chains.{n}: expected unit vectors, got norms {norm.round(6).tolist()}")
    return out


class ContactJacobian:
    """Per-world vertical contact Jacobians of both soles (Warp, zero-copy torch in/out).

    Args:
        chains: FootChains-like object (``body_pos`` (2, K, 3), ``body_quat`` (2, K, 4) wxyz, ``joint_axis`` (2, K, 3),
            ``joint_pos`` (2, K, 3), ``joint_index`` (2, K), ``sole_point`` (2, 3)), e.g. ``g1_model.foot_chains()``.
        device: Warp device, ``"cpu"`` or ``"cuda:N"``.
        num_joints: actuated joints (columns of J), 29 for the G1.
        coords_per_world: Newton coordinates per world (free joint pos 3 + quat xyzw 4, then the joints), 36 for the G1.
    """

    def __init__(self, chains, device: str, *, num_joints: int = 29, coords_per_world: int | None = None):
        if not isinstance(num_joints, int) or num_joints < 1:
            raise ValueError(f"num_joints: expected a positive int, got {num_joints!r}")
        coords_per_world = 7 + num_joints if coords_per_world is None else coords_per_world
        if not isinstance(coords_per_world, int) or coords_per_world < 7 + num_joints:
            raise ValueError(f"coords_per_world: expected an int >= {7 + num_joints}, got {coords_per_world!r}")
        arrays = _chain_arrays(chains, num_joints)
        self.device = str(wp.get_device(device))
        self.torch_device = torch.device(self.device)
        self.num_joints = num_joints
        self.coords_per_world = coords_per_world
        self.chains = arrays
        quat_xyzw = arrays["body_quat"][..., [1, 2, 3, 0]] / np.linalg.norm(arrays["body_quat"], axis=-1, keepdims=True)
        body_tf = np.concatenate((arrays["body_pos"], quat_xyzw), axis=-1).astype(np.float32)
        chains_wp = self._device_chains = LegChains()
        chains_wp.body_tf = wp.array(body_tf, dtype=wp.transform, device=self.device)
        chains_wp.joint_axis = wp.array(arrays["joint_axis"].astype(np.float32), dtype=wp.vec3, device=self.device)
        chains_wp.joint_anchor = wp.array(arrays["joint_pos"].astype(np.float32), dtype=wp.vec3, device=self.device)
        chains_wp.joint_index = wp.array(arrays["joint_index"].astype(np.int32), dtype=wp.int32, device=self.device)
        chains_wp.sole_point = wp.array(arrays["sole_point"].astype(np.float32), dtype=wp.vec3, device=self.device)

    def _chain_args(self):
        return [self._device_chains]

    def from_proprio(
        self,
        q: torch.Tensor,
        projected_gravity: torch.Tensor,
        *,
        out_J: torch.Tensor | None = None,
        out_sole_height: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """J_n and sole heights from joint angles and the IMU's projected gravity.

        Args:
            q: joint angles, shape (B, num_joints), float32, on this device [rad].
            projected_gravity: gravity direction in the pelvis frame, shape (B, 3), float32 (normalised in-kernel;
                a zero vector gives a zero J).
            out_J, out_sole_height: optional output buffers (B, 2, num_joints) and (B, 2), float32, reused as given.

        Returns:
            ``(J, sole_height)``: (B, 2, num_joints) [m/rad] and (B, 2) [m], float32. Not differentiable.
        """
        check_tensor(q, "q", shape=(None, self.num_joints), dtype=torch.float32, device=self.torch_device)
        B = q.shape[0]
        check_tensor(
            projected_gravity, "projected_gravity", shape=(B, 3), dtype=torch.float32, device=self.torch_device
        )
        J = self._torch_out(out_J, "out_J", (B, NUM_FEET, self.num_joints))
        sole_height = self._torch_out(out_sole_height, "out_sole_height", (B, NUM_FEET))
        if B:
            launch(
                _from_proprio_kernel,
                (B, NUM_FEET),
                inputs=[warp_arg(q.reshape(-1)), self.num_joints, warp_arg(projected_gravity, wp.vec3)]
                + self._chain_args(),
                outputs=[warp_arg(J), warp_arg(sole_height)],
                device=self.device,
            )
        return J, sole_height

    def from_state(
        self,
        joint_q: wp.array,
        num_worlds: int,
        out_J: wp.array | None = None,
        *,
        out_sole_height: wp.array | None = None,
    ) -> wp.array:
        """J_n from Newton's flat generalised coordinates, gravity taken from each pelvis quaternion in-kernel.

        Args:
            joint_q: ``state.joint_q``, shape (num_worlds * coords_per_world,), float32, on this device; per world
                pelvis position (3), pelvis quaternion **xyzw** (4), then the joint angles [rad].
            num_worlds: N.
            out_J: optional output (N, 2, num_joints) float32 Warp array, reused as given.
            out_sole_height: optional (N, 2) float32 Warp array receiving the sole heights [m].

        Returns:
            J as a Warp array (N, 2, num_joints) [m/rad]; ``wp.to_torch(J)`` views it as a torch tensor (no copy).
            Launched on Warp's current stream (like Newton's own kernels), so it can sit inside a captured graph
            when ``out_J`` is given.
        """
        if not isinstance(num_worlds, int) or num_worlds < 0:
            raise ValueError(f"num_worlds: expected an int >= 0, got {num_worlds!r}")
        if not isinstance(joint_q, wp.array) or joint_q.dtype != wp.float32 or joint_q.ndim != 1:
            raise TypeError(f"joint_q: expected a 1-d float32 wp.array, got {_describe(joint_q)}")
        if str(joint_q.device) != self.device:
            raise ValueError(f"joint_q: expected an array on {self.device!r}, got one on {str(joint_q.device)!r}")
        if joint_q.shape[0] < num_worlds * self.coords_per_world:
            raise ValueError(
                f"joint_q: {num_worlds} worlds need {num_worlds * self.coords_per_world} coordinates "
                f"({self.coords_per_world} per world), got {joint_q.shape[0]}"
            )
        if not joint_q.is_contiguous:
            raise ValueError("joint_q: expected a contiguous array")
        out_J = self._warp_out(out_J, "out_J", (num_worlds, NUM_FEET, self.num_joints))
        if out_sole_height is not None:
            self._warp_out(out_sole_height, "out_sole_height", (num_worlds, NUM_FEET))
        if num_worlds:
            launch(
                _from_state_kernel,
                (num_worlds, NUM_FEET),
                inputs=[joint_q, self.coords_per_world] + self._chain_args(),
                outputs=[out_J, out_sole_height],
                device=self.device,
                on_torch_stream=False,
            )
        return out_J

    def _torch_out(self, out: torch.Tensor | None, name: str, shape: tuple[int, ...]) -> torch.Tensor:
        if out is None:
            return torch.empty(shape, dtype=torch.float32, device=self.torch_device)
        return check_tensor(out, name, shape=shape, dtype=torch.float32, device=self.torch_device)

    def _warp_out(self, out: wp.array | None, name: str, shape: tuple[int, ...]) -> wp.array:
        if out is None:
            return wp.empty(shape, dtype=wp.float32, device=self.device)
        if not isinstance(out, wp.array) or out.dtype != wp.float32 or tuple(out.shape) != shape:
            raise ValueError(f"{name}: expected a float32 wp.array of shape {shape}, got {_describe(out)}")
        if str(out.device) != self.device or not out.is_contiguous:
            raise ValueError(f"{name}: expected a contiguous array on {self.device!r}")
        return out


def _describe(a) -> str:
    if isinstance(a, wp.array):
        return f"wp.array(shape={tuple(a.shape)}, dtype={a.dtype.__name__}, device={a.device})"
    return type(a).__name__


# ---------------------------------------------------------------------------------------------------------------------
# References


def _quat_wxyz_to_matrix(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(quat / np.linalg.norm(quat, axis=-1, keepdims=True), -1, 0)
    return np.stack(
        (
            np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)), -1),
            np.stack((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)), -1),
            np.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), -1),
        ),
        -2,
    )


def _mv(R, v):
    """Batched matrix-vector product: R (B, 3, 3) times v (3,) or (B, 3) -> (B, 3) (NumPy or torch)."""
    return (R @ v.reshape(-1, 3, 1))[..., 0]


def _axis_angle_matrix(axis, angle, lib):
    """Rodrigues: batched rotation matrices (B, 3, 3) about a unit ``axis`` (3,) by ``angle`` (B,)."""
    K = lib.zeros((3, 3), dtype=angle.dtype) if lib is np else torch.zeros(3, 3, dtype=angle.dtype, device=angle.device)
    K[0, 1], K[0, 2], K[1, 2] = -axis[2], axis[1], -axis[0]
    K[1, 0], K[2, 0], K[2, 1] = axis[2], -axis[1], axis[0]
    eye = lib.eye(3, dtype=angle.dtype) if lib is np else torch.eye(3, dtype=angle.dtype, device=angle.device)
    s, c = lib.sin(angle)[:, None, None], lib.cos(angle)[:, None, None]
    return eye + s * K + (1 - c) * (K @ K)


def sole_positions_reference(chains, q) -> np.ndarray:
    """NumPy float64 forward kinematics: sole centres in the pelvis frame, shape (B, 2, 3) [m], for q (B, n) [rad]."""
    arrays = _chain_arrays(chains, np.asarray(q).shape[1])
    q = np.asarray(q, dtype=np.float64)
    out = np.zeros((q.shape[0], NUM_FEET, 3))
    for foot in range(NUM_FEET):
        R = np.broadcast_to(np.eye(3), (q.shape[0], 3, 3))
        t = np.zeros((q.shape[0], 3))
        for k in range(arrays["body_pos"].shape[1]):
            t = t + _mv(R, arrays["body_pos"][foot, k])
            R = R @ _quat_wxyz_to_matrix(arrays["body_quat"][foot, k])
            anchor = arrays["joint_pos"][foot, k]
            Rj = _axis_angle_matrix(arrays["joint_axis"][foot, k], q[:, arrays["joint_index"][foot, k]], np)
            t = t + _mv(R, anchor - _mv(Rj, anchor))
            R = R @ Rj
        out[:, foot] = t + _mv(R, arrays["sole_point"][foot])
    return out


def contact_jacobian_reference(chains, q, projected_gravity, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """J_n by central finite differences of :func:`sole_positions_reference` (float64); returns (J, sole_height)."""
    q = np.asarray(q, dtype=np.float64)
    up = -np.asarray(projected_gravity, dtype=np.float64)
    up = up / np.linalg.norm(up, axis=-1, keepdims=True)
    def height(qq):
        return np.einsum("bfk,bk->bf", sole_positions_reference(chains, qq), up)
    J = np.zeros((q.shape[0], NUM_FEET, q.shape[1]))
    for j in range(q.shape[1]):
        dq = np.zeros_like(q)
        dq[:, j] = eps
        J[:, :, j] = (height(q + dq) - height(q - dq)) / (2 * eps)
    return J, height(q)


def _chain_walk_torch(arrays: dict, q: torch.Tensor, foot: int):
    """Forward kinematics of one leg chain in the pelvis frame (plain torch, batched): hinge anchors and unit axes
    (B, k, 3), the sole point (B, 3) [m] and the foot's orientation (B, 3, 3)."""
    opts = {"dtype": q.dtype, "device": q.device}
    B = q.shape[0]
    R = torch.eye(3, **opts).expand(B, 3, 3)
    t = torch.zeros(B, 3, **opts)
    anchors, axes = [], []
    for k in range(arrays["body_pos"].shape[1]):
        t = t + _mv(R, torch.as_tensor(arrays["body_pos"][foot, k], **opts))
        R = R @ torch.as_tensor(_quat_wxyz_to_matrix(arrays["body_quat"][foot, k]), **opts)
        anchor = torch.as_tensor(arrays["joint_pos"][foot, k], **opts)
        axis = torch.as_tensor(arrays["joint_axis"][foot, k], **opts)
        anchors.append(t + _mv(R, anchor))
        axes.append(_mv(R, axis))
        Rj = _axis_angle_matrix(axis, q[:, int(arrays["joint_index"][foot, k])], torch)
        t = t + _mv(R, anchor - _mv(Rj, anchor))
        R = R @ Rj
    p = t + _mv(R, torch.as_tensor(arrays["sole_point"][foot], **opts))
    return torch.stack(anchors, 1), torch.stack(axes, 1), p, R


def contact_jacobian_torch(
    chains, q: torch.Tensor, projected_gravity: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Plain-torch analytic equivalent of :meth:`ContactJacobian.from_proprio` (any float dtype, batched)."""
    J6, up, p = foot_wrench_jacobian_torch(chains, q, projected_gravity, sole_positions=True)
    return torch.einsum("bfrn,br->bfn", J6[:, :, :3], up), torch.einsum("bfr,br->bf", p, up)


def foot_wrench_jacobian_torch(chains, q: torch.Tensor, projected_gravity: torch.Tensor, *,
                               sole_positions: bool = False):
    """The full 6D Jacobian of each sole point (beyond the paper's vertical rows; plain torch, any float dtype).

    Rows 0-2: d(sole point)/dq [m/rad], rows 3-5: the foot's angular velocity per joint rate [rad/rad], both in the
    pelvis frame; a foot wrench (force F [N] at the sole point, moment M [N m]) maps to joint torques
    tau = J_lin^T F + J_ang^T M. Its vertical force is up^T F, whatever the centre of pressure and the friction.

    Args:
        q: (B, n) [rad]; projected_gravity: (B, 3) unit gravity in the pelvis frame (up = its negative).
    Returns:
        J6 (B, 2, 6, n) and up (B, 3); with ``sole_positions`` also the sole points (B, 2, 3) [m].
    """
    arrays = _chain_arrays(chains, q.shape[1])
    up = -torch.nn.functional.normalize(projected_gravity, dim=-1)
    J6 = torch.zeros(q.shape[0], NUM_FEET, 6, q.shape[1], dtype=q.dtype, device=q.device)
    soles = []
    for foot in range(NUM_FEET):
        anchors, axes, p, _ = _chain_walk_torch(arrays, q, foot)
        cols = torch.as_tensor(arrays["joint_index"][foot], device=q.device)
        J6[:, foot, :3, cols] = torch.linalg.cross(axes, p[:, None] - anchors, dim=-1).transpose(1, 2)
        J6[:, foot, 3:, cols] = axes.transpose(1, 2)
        soles.append(p)
    return (J6, up, torch.stack(soles, 1)) if sole_positions else (J6, up)
