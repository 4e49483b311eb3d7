"""Where a frozen GRF critic errs along the gait: the forces an impact reward sees against the simulator's truth of
the same kind, binned by each foot's contact phase (issue: QuietWalk itself, the critic-exploitation check).

A policy that lowers its critic's force but not the true one (``d2.critic_exploitation``) has found states where the
critic under-predicts; this module says which: swing (the foot in the air: a critic that reads force there is
wrong), touchdown (the step a foot lands in, a swing foot's tap included), or stance (body-weight support). Per phase
it reports the share of foot-steps, the mean true and predicted force, the bias and RMSE, and the phase's share of
the penalised sum of squares, predicted and true: a phase whose predicted share is far below its true share is where
the penalty does not reach. ``landing_substeps`` says where in the control step the landings fall: a critic that reads
the step-end state sees fewer post-impact substeps of a landing late in the step.
"""

from __future__ import annotations

import numpy as np
import torch

from .rollout import StepInfo

PHASES = ("swing", "touchdown", "stance")
TRUTHS = ("peak", "mean")
"""The truth a critic is scored against: ``peak`` (``env.grf_max``, the max over the step's substeps: a landing-peak
head's label, what D2's impact term penalises) or ``mean`` (``env.grf_mean``: the paper's step-mean force)."""
ONSET_THRESHOLD_N = 1.0
"""[N] a 500 Hz substep force above this is contact: where a landing begins within its control step."""
TWO_STEP_KEYS = ("true_n", "pred_n", "bias_n", "rmse_n")
"""What ``touchdown_two_steps`` reports of the touchdowns priced over their step and the next (beside ``n``)."""


class CriticPhaseObserver:
    """Records, after the first ``skip_s`` seconds (the histories fill, the standing start), per step and foot of
    every live world: ``provider(env)`` (N, 2) [N], the truth (``truth``: "peak" or "mean") and the phase (0 swing,
    1 touchdown, 2 stance; ``env.contact`` and ``env.first_contact`` of the step, the contact the gait terms read)."""

    name = "critic_phases"

    def __init__(self, provider, truth: str = "peak", skip_s: float = 0.1):
        if truth not in TRUTHS:
            raise ValueError(f"truth: expected one of {TRUTHS}, got {truth!r}")
        self.provider, self.truth, self.skip_s = provider, truth, float(skip_s)

    def start(self, env, steps: int) -> None:
        self.rows: list[tuple[np.ndarray, ...]] = []
        self.two_step_rows: list[tuple[np.ndarray, np.ndarray]] = []
        self.prev = None
        self.step, self.skip_steps = 0, round(self.skip_s / env.dt)

    def observe(self, env, info: StepInfo) -> None:
        pred = self.provider(env)  # every step: the predictor's histories advance with the env
        self.step += 1
        if self.step <= self.skip_steps:
            return
        true = env.grf_max if self.truth == "peak" else env.grf_mean
        phase = torch.where(env.first_contact > 0, 1, torch.where(env.contact, 2, 0))
        # the substep a foot's force first exceeds 1 N in this step (-1: none, or no 500 Hz record): where in the
        # control step a landing falls, which a critic reading 50 Hz histories may see differently
        onset = torch.full_like(phase, -1)
        substeps = getattr(env, "grf_substeps", None)  # (N, S, 2) [N] with record_substeps
        if substeps is not None:
            above = substeps > ONSET_THRESHOLD_N
            onset = torch.where(above.any(dim=1), above.int().argmax(dim=1), -1).to(phase.device)
        keep = (info.alive & ~info.dones).to(pred.device)  # a world reset this step holds its fresh state
        self.rows.append(tuple(t[keep].detach().cpu().numpy() for t in (pred, true, phase, onset)))
        # a landing priced over its touchdown step and the next: the max of each over the two steps, for the
        # touchdowns of the step before (a landing late in its step shows in the next step's histories)
        if self.prev is not None:
            prev_pred, prev_true, prev_phase, prev_keep = self.prev
            landed = (prev_phase == 1) & (prev_keep & keep)[:, None]
            self.two_step_rows.append(tuple(torch.maximum(a, b)[landed].detach().cpu().numpy()
                                            for a, b in ((prev_pred, pred), (prev_true, true))))  # fmt: skip
        self.prev = tuple(t.detach().clone() for t in (pred, true.to(pred.device), phase.to(pred.device), keep))

    def result(self) -> dict:
        if not self.rows:
            raise ValueError(f"critic phases: no step observed after the first {self.skip_s:g} s")
        pred, true, phase, onset = (np.concatenate([r[i] for r in self.rows]) for i in range(4))
        table = phase_table(pred, true, phase)
        if (onset >= 0).any():
            table["touchdown_by_onset_substep"] = onset_table(pred, true, phase, onset)
        if self.two_step_rows:
            two_pred, two_true = (np.concatenate([r[i] for r in self.two_step_rows]) for i in range(2))
            if two_pred.size:
                scored = phase_table(two_pred, two_true, np.ones_like(two_pred))["all"]
                table["touchdown_two_steps"] = {"n": int(two_pred.size), **{k: scored[k] for k in TWO_STEP_KEYS}}
        return table


def onset_table(pred: np.ndarray, true: np.ndarray, phase: np.ndarray, onset: np.ndarray) -> dict:
    """{substep: {"n", "true_n", "pred_n", "bias_n"}} over the touchdown foot-steps (phase 1), by the substep of the
    step their contact begins in (arrays of one shape; ``onset`` -1 where unknown): whether the critic reads a
    landing differently by where in the control step it falls."""
    pred, true, phase, onset = (np.asarray(a).ravel() for a in (pred, true, phase, onset))
    out = {}
    for sub in np.unique(onset[(phase == 1) & (onset >= 0)]):
        m = (phase == 1) & (onset == sub)
        e = pred[m] - true[m]
        out[str(int(sub))] = {"n": int(m.sum()), "true_n": round(float(true[m].mean()), 1),
                              "pred_n": round(float(pred[m].mean()), 1), "bias_n": round(float(e.mean()), 1)}  # fmt: skip
    return out


def phase_table(pred: np.ndarray, true: np.ndarray, phase: np.ndarray) -> dict:
    """{phase: {"share", "true_n", "pred_n", "bias_n", "rmse_n", "true_f2_share", "pred_f2_share"}} over the foot-steps
    (arrays of one shape: predicted and true force [N], phase codes 0/1/2), plus "all"."""
    pred, true, phase = (np.asarray(a, dtype=np.float64).ravel() for a in (pred, true, phase))
    if not (pred.shape == true.shape == phase.shape) or pred.size == 0:
        raise ValueError(f"phase_table: expected equal, non-empty arrays, got {pred.shape}, {true.shape}, {phase.shape}")
    total_true, total_pred = float(np.sum(true**2)), float(np.sum(pred**2))
    out = {}
    for code, name in [*enumerate(PHASES), (None, "all")]:
        m = np.ones_like(phase, dtype=bool) if code is None else phase == code
        if not m.any():
            out[name] = {"share": 0.0}
            continue
        e = pred[m] - true[m]
        out[name] = {"share": round(float(m.mean()), 4), "true_n": round(float(true[m].mean()), 1),
                     "pred_n": round(float(pred[m].mean()), 1), "bias_n": round(float(e.mean()), 1),
                     "rmse_n": round(float(np.sqrt(np.mean(e**2))), 1),
                     "true_f2_share": round(float(np.sum(true[m] ** 2)) / max(total_true, 1e-12), 4),
                     "pred_f2_share": round(float(np.sum(pred[m] ** 2)) / max(total_pred, 1e-12), 4)}  # fmt: skip
    return out


def phase_markdown(tables: dict[str, dict]) -> str:
    """{policy: phase_table(...)} -> one Markdown table (a row per policy and phase)."""
    lines = [("| policy | phase | share | true [N] | predicted [N] | bias [N] | RMSE [N] | true f^2 share | "
              "predicted f^2 share |"), "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for policy, table in tables.items():
        for name in (*PHASES, "all"):
            r = table[name]
            if not r.get("share"):
                continue
            lines.append(f"| {policy} | {name} | {r['share']:.2f} | {r['true_n']:.0f} | {r['pred_n']:.0f} | "
                         f"{r['bias_n']:+.0f} | {r['rmse_n']:.0f} | {r['true_f2_share']:.2f} | {r['pred_f2_share']:.2f} |")  # fmt: skip
    two = {p: t["touchdown_two_steps"] for p, t in tables.items() if t.get("touchdown_two_steps")}
    if two:
        lines += ["", "touchdowns priced over their step and the next (the max of each over the two steps)", "",
                  "| policy | touchdowns | true [N] | predicted [N] | bias [N] | RMSE [N] |", "|" + "---|" * 6]
        lines += [f"| {p} | {r['n']} | {r['true_n']:.0f} | {r['pred_n']:.0f} | {r['bias_n']:+.0f} | "
                  f"{r['rmse_n']:.0f} |" for p, r in two.items()]  # fmt: skip
    onsets = {p: t["touchdown_by_onset_substep"] for p, t in tables.items() if t.get("touchdown_by_onset_substep")}
    if onsets:
        lines += ["", "touchdown steps by the substep their contact begins in (0 = first)", "",
                  "| policy | substep | touchdowns | true [N] | predicted [N] | bias [N] |", "|" + "---|" * 6]
        for policy, by_sub in onsets.items():
            for sub, r in by_sub.items():
                lines.append(f"| {policy} | {sub} | {r['n']} | {r['true_n']:.0f} | {r['pred_n']:.0f} | "
                             f"{r['bias_n']:+.0f} |")
    return "\n".join(lines)


def _per_foot(a: np.ndarray) -> np.ndarray:
    """(T, N, 2, S) substep arrays -> (N * 2, T * S): one 500 Hz series per foot of every world."""
    return a.transpose(1, 2, 0, 3).reshape(-1, a.shape[0] * a.shape[3])


def _landing_onsets(contact: np.ndarray, min_swing_substeps: int) -> np.ndarray:
    """Indices in one foot's 500 Hz contact series (bool (K,)) where a contact begins after at least
    ``min_swing_substeps`` substeps without one."""
    onsets = np.flatnonzero(contact[1:] & ~contact[:-1]) + 1
    before = np.concatenate([[0], np.cumsum(contact)])
    quiet = before[onsets] - before[np.maximum(onsets - min_swing_substeps, 0)] == 0
    return onsets[quiet & (onsets >= min_swing_substeps)]


def landing_impulse_per_speed(substep_grf: np.ndarray, substep_z: np.ndarray, sim_dt: float, *, substeps: int = 3,
                              threshold_n: float = 1.0, min_swing_substeps: int = 20,
                              min_speed_mps: float = 0.05) -> np.ndarray:  # fmt: skip
    """(L,) [kg] per landing: the force impulse of its first ``substeps`` contact substeps [N s] over the striking
    speed [m/s] (the lowest point's descent over the substep before contact), from ``SubstepObserver.result()``'s
    ``substep_grf`` [N] and ``substep_sole_z`` [m] (T, N, 2, S). For a rigid collision it is the mass that met the
    floor; at 500 Hz it also holds the start of the body-weight loading, so it compares policies, not absolutes.
    Landings slower than ``min_speed_mps`` are left out (a foot set down, not struck)."""
    g, z = np.asarray(substep_grf), np.asarray(substep_z)
    if g.ndim != 4 or g.shape != z.shape:
        raise ValueError(f"substep_grf, substep_z: expected equal shapes (T, N, 2, S), got {g.shape} and {z.shape}")
    out = []
    for force, height in zip(_per_foot(g), _per_foot(z)):
        for i in _landing_onsets(force > threshold_n, min_swing_substeps):
            speed = (height[i - 2] - height[i - 1]) / sim_dt
            if speed >= min_speed_mps and i + substeps <= force.shape[0]:
                out.append(float(force[i : i + substeps].sum()) * sim_dt / speed)
    return np.asarray(out)


def landing_substeps(substep_grf: np.ndarray, *, threshold_n: float = ONSET_THRESHOLD_N,
                     min_swing_substeps: int = 20) -> np.ndarray:
    """Histogram (S,) of the substep within its control step (0 = the first of S) at which each landing's contact
    begins, from the 500 Hz forces ``substep_grf`` (T, N, 2, S) [N] (``SubstepObserver.result()``): a landing is a
    force rising above ``threshold_n`` after at least ``min_swing_substeps`` substeps without contact (taps and
    flickers within a stance are not landings)."""
    g = np.asarray(substep_grf)
    if g.ndim != 4:
        raise ValueError(f"substep_grf: expected (T, N, 2, S), got shape {g.shape}")
    sub = g.shape[-1]
    hist = np.zeros(sub, dtype=int)
    for row in _per_foot(g > threshold_n):
        np.add.at(hist, _landing_onsets(row, min_swing_substeps) % sub, 1)
    return hist
