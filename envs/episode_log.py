"""The env's log: the values rsl-rl's ``extras["log"]`` carries each step (per-second episode rewards of the
episodes that ended, termination shares, touchdown and impact metrics), kept in one device buffer so that the step
writes them without a host sync and a captured step graph writes the same memory."""

from __future__ import annotations

import torch


class EpisodeLog:
    """Mixed into ``G1Env``: builds ``self._log`` and writes it from the step's buffers (``episode_sums``,
    ``first_contact``, ``landing_force``, ``grf_max``, ``grf_mean``, the impact forces used)."""

    _LOG_KEYS = ("Episode_Termination/fall", "Episode_Termination/time_out", "Episode_Termination/non_finite",
                 "Metrics/landing_force", "Metrics/touchdown_speed", "Metrics/grf_max", "Metrics/non_finite_actions",
                 "Metrics/impact_f2_reward", "Metrics/impact_f2_true_mean", "Metrics/impact_f2_true_peak",
                 "Metrics/impact_f2_true_like")  # fmt: skip

    def _make_log(self) -> None:
        """``self._log``: {name: 0-d view} into one buffer (reward terms first), updated in place every step (a
        captured step graph writes the same memory); ``extras["log"]`` hands out a copy of it."""
        keys = [f"Episode_Reward/{k}" for k in self._reward_terms] + list(self._LOG_KEYS)
        old = getattr(self, "_log", {})
        self._log_buf = torch.stack([old.get(k, torch.zeros((), device=self.device)) for k in keys]).clone()
        self._log = dict(zip(keys, self._log_buf.unbind(0)))
        k = len(self._reward_terms)  # the slices the step writes at once, in _LOG_KEYS order after the reward terms
        self._log_rewards = self._log_buf[:k]
        self._log_terminations = self._log_buf[k : k + 3]  # fall, time_out, non_finite
        self._log_touchdown = self._log_buf[k + 3 : k + 5]  # landing_force, touchdown_speed

    def _log_episodes(self, dones, fell, time_out, non_finite) -> None:
        if self.device.type == "cpu" and not bool(dones.any()):  # nothing ended (free to test on the CPU)
            self._log_terminations.zero_()
            self._log_contacts()
            return
        ep_s = self.episode_length_buf.float() * self.dt
        count = dones.sum()
        per_s = self.episode_sums / ep_s.clamp(min=self.dt)[:, None]
        means = torch.sum(per_s.masked_fill(~dones[:, None], 0.0), dim=0) / count.clamp(min=1)
        torch.where(count > 0, means, self._log_rewards, out=self._log_rewards)
        counts = torch.stack([fell.sum(), time_out.sum(), non_finite.sum()]).float()
        self._log_terminations.copy_(counts * self._termination_log_scale)
        self.non_finite_resets += non_finite.sum()
        self._log_contacts()

    def _log_contacts(self) -> None:
        first = self.first_contact > 0
        # the means over this step's touchdowns of the landing force and touchdown speed (adjacent in the log buffer);
        # the previous values stay when no foot touched down (no host sync)
        count = first.sum()
        sums = torch.stack([self.landing_force, self._touchdown_speed]).masked_fill(~first, 0.0).sum(dim=(1, 2))
        torch.where(count > 0, sums / count.clamp(min=1), self._log_touchdown, out=self._log_touchdown)
        self._log["Metrics/grf_max"].copy_(self.grf_max.amax(1).mean())
        # f_L^2 + f_R^2 [N^2], world mean: of the forces the impact term penalises (a GRF predictor's when plugged in)
        # and of the true step-mean force, so that a policy exploiting a frozen critic shows as the two parting
        # (the forces the impact term used this step: 0 stays logged where no impact term runs)
        if self._impact_forces_used is not None:
            self._log["Metrics/impact_f2_reward"].copy_(torch.square(self._impact_forces_used).sum(1).mean())
        self._log["Metrics/impact_f2_true_mean"].copy_(torch.square(self.grf_mean).sum(1).mean())
        # and of the true within-step peak (grf_max): the like-for-like truth of a landing-peak head and of the oracle
        self._log["Metrics/impact_f2_true_peak"].copy_(torch.square(self.grf_max).sum(1).mean())
        # and of the truth the penalised forces stand for, with the same touchdown scope: the step mean for a step-mean
        # critic, the peak for a peak head or the oracle (the like-for-like comparison of the exploitation check)
        if self._impact_truth_used is not None:
            self._log["Metrics/impact_f2_true_like"].copy_(torch.square(self._impact_truth_used).sum(1).mean())
