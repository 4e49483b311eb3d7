"""Curriculum: ordered stages that change command ranges, impact alpha, footwear mix and reward weights, entered on
schedule (iteration) and, optionally, on performance (tracking reward). Its state (the stage index, and when each
stage was entered) is saved in checkpoints so a resumed run is in the same stage and a shipped policy can say how it
got there."""

from __future__ import annotations

from .config import CurriculumStage


class Curriculum:
    def __init__(self, stages: list[CurriculumStage]):
        self.stages = list(stages)
        self.stage_index = -1
        # [{"stage", "iteration", "tracking"}] per stage entered, in order: the curriculum history a shipped JSON keeps
        self.entered: list[dict] = []

    @property
    def stage_name(self) -> str:
        return self.stages[self.stage_index].name if self.stage_index >= 0 else "-"

    def update(self, iteration: int, env, tracking: float) -> bool:
        """Enter the next stage(s) whose conditions hold; returns True when the stage changed."""
        changed = False
        while self.stage_index + 1 < len(self.stages):
            nxt = self.stages[self.stage_index + 1]
            if iteration < nxt.start_iteration or (nxt.min_tracking is not None and tracking < nxt.min_tracking):
                break
            # a checkpoint without the record of when stages were entered waits for nothing
            entered_at = self.entered[-1].get("iteration") if self.entered and self.stage_index >= 0 else None
            if entered_at is not None and iteration - int(entered_at) < nxt.after_previous:
                break
            self.stage_index += 1
            apply_stage(nxt, env)
            self.entered.append({"stage": nxt.name, "iteration": int(iteration), "tracking": round(float(tracking), 3)})
            changed = True
        return changed

    def state_dict(self) -> dict:
        return {"stage_index": self.stage_index, "entered": list(self.entered)}

    def load_state_dict(self, d: dict, env) -> None:
        """Restore the stage and re-apply every stage up to it, in order (checkpoints without ``entered``: an empty
        history)."""
        idx = int(d["stage_index"])
        if idx >= len(self.stages):
            raise ValueError(f"curriculum: checkpoint is in stage {idx}, this config has {len(self.stages)} stages")
        self.stage_index = -1
        for i in range(idx + 1):
            apply_stage(self.stages[i], env)
            self.stage_index = i
        self.entered = list(d.get("entered", []))


def apply_stage(stage: CurriculumStage, env) -> None:
    c = env.cfg.commands
    for name in ("lin_vel_x", "lin_vel_y", "ang_vel_z"):
        value = getattr(stage, name)
        if value is not None:
            setattr(c, name, tuple(value))
    if stage.impact_alpha is not None:
        env.cfg.rewards.impact_alpha = float(stage.impact_alpha)
        env.impact_alpha.fill_(float(stage.impact_alpha))
    for name, weight in stage.reward_weights.items():
        env.set_reward_weight(name, weight)
    if stage.footwear is not None:
        if not hasattr(env, "set_footwear"):
            raise ValueError(f"curriculum stage {stage.name!r}: this env cannot switch footwear")
        env.set_footwear(tuple(stage.footwear))
