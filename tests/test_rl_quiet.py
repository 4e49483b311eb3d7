"""D2 and its controls: the same curriculum but for the named change; the predictor-fed impact term cannot see the
ground truth; warm start from D1; the contact-velocity term."""

import json

import pytest
import torch

from quietwalk_warp.rl.config import (ALPHA_SWEEP, D2_ALPHA, PRESETS, final_alpha, preset_g1_contact_velocity,
                                      preset_g1_d1_continued, preset_g1_quiet, preset_g1_quiet_oracle,
                                      with_alpha)  # fmt: skip


def _stages(cfg):
    return [(s.name, s.start_iteration, s.min_tracking, s.footwear) for s in cfg.curriculum]


def test_controls_share_d2s_curriculum_but_for_the_named_change():
    d2, oracle = preset_g1_quiet(8, "cpu"), preset_g1_quiet_oracle(8, "cpu")
    cont, cv = preset_g1_d1_continued(8, "cpu"), preset_g1_contact_velocity(8, "cpu")
    assert _stages(d2) == _stages(oracle) == _stages(cont) == _stages(cv)
    # a fixed schedule: every run enters each stage at the same iteration (a tracking gate would let them drift apart)
    assert [s.min_tracking for s in d2.curriculum] == [None] * len(d2.curriculum)
    assert {c.max_iterations for c in (d2, oracle, cont, cv)} == {d2.max_iterations}
    alphas = lambda c: [s.impact_alpha for s in c.curriculum]  # noqa: E731
    assert alphas(d2) == alphas(oracle) and max(alphas(d2)) > 0
    assert max(alphas(cont)) == 0 and max(alphas(cv)) == 0
    assert all(not s.reward_weights for c in (d2, oracle, cont) for s in c.curriculum)
    assert [s.reward_weights.get("contact_velocity", 0) < 0 for s in cv.curriculum] == [True] * len(cv.curriculum)
    assert d2.curriculum[-1].footwear == ("barefoot", "skate_shoe", "sneaker", "high_heel")
    for c in (d2, oracle, cont, cv):  # D1's task: gait clock, DR and latency stay on
        assert c.env.gait.enabled and c.env.domain_rand.enabled and c.env.rewards.weights.get("gait_contact", 0) > 0


def test_d2_without_a_predictor_is_refused(tmp_path, capsys):
    from quietwalk_warp.cli import main

    rc = main(["train", "--preset", "g1-quiet", "--num-envs", "2", "--device", "cpu", "--run-dir", str(tmp_path / "r"),
               "--dry-run"])  # fmt: skip
    assert rc == 2 and "--grf-predictor" in capsys.readouterr().err
    assert set(PRESETS) >= {"g1-quiet", "g1-quiet-oracle", "g1-d1-continued", "g1-contact-velocity"}


def _without_alpha(cfg) -> dict:
    d = cfg.to_dict()
    for s in d["curriculum"]:
        s.pop("impact_alpha")
    return d


def test_the_alpha_sweep_changes_alpha_alone(tmp_path, capsys):
    from quietwalk_warp.cli import main

    assert len(ALPHA_SWEEP) >= 3 and D2_ALPHA in ALPHA_SWEEP
    base = preset_g1_quiet(8, "cpu")
    for alpha in ALPHA_SWEEP:
        for preset in (preset_g1_quiet, preset_g1_quiet_oracle):
            cfg = with_alpha(preset(8, "cpu"), alpha)
            assert final_alpha(cfg) == pytest.approx(alpha) and final_alpha(cfg.to_dict()) == pytest.approx(alpha)
            assert [s.impact_alpha / alpha for s in cfg.curriculum] == \
                pytest.approx([s.impact_alpha / D2_ALPHA for s in base.curriculum])  # the same stage fractions
        assert _without_alpha(with_alpha(preset_g1_quiet(8, "cpu"), alpha)) == _without_alpha(base)  # seed, stages...
    for control in (preset_g1_d1_continued, preset_g1_contact_velocity):
        with pytest.raises(ValueError, match="no impact term"):
            with_alpha(control(8, "cpu"), 1e-5)
    with pytest.raises(ValueError, match="alpha > 0"):
        with_alpha(preset_g1_quiet(8, "cpu"), 0.0)
    args = ["train", "--preset", "g1-quiet-oracle", "--num-envs", "2", "--device", "cpu", "--dry-run",
            "--run-dir", str(tmp_path / "r")]  # fmt: skip
    assert main(args + ["--alpha", "3e-6"]) == 0
    dry = json.loads(capsys.readouterr().out)
    assert [s["impact_alpha"] for s in dry["curriculum"]] == pytest.approx([0.6e-6, 1.5e-6, 3e-6, 3e-6])
    # the curriculum writes alpha at each stage: a --set of it would be lost silently, so it is refused
    assert main(args + ["--set", "env.rewards.impact_alpha=1e-5"]) == 2
    assert "--alpha" in capsys.readouterr().err
    assert main(args[:2] + ["g1-d1-continued"] + args[3:] + ["--alpha", "1e-5"]) == 2


@pytest.mark.slow
def test_predictor_fed_impact_reward_ignores_the_true_grf():
    from quietwalk_warp.envs.config import g1_stand
    from quietwalk_warp.envs.g1 import G1Env

    forces = torch.tensor([[300.0, 150.0], [20.0, 600.0]])
    env = G1Env(g1_stand(num_envs=2, device="cpu"), grf_provider=lambda e: forces)
    env.impact_alpha.fill_(1e-5)
    env.step(torch.zeros(2, 29))
    before = env.impact_reward().clone()
    torch.testing.assert_close(before, -1e-5 * (forces**2).sum(1))
    for t in (env.grf_max, env.grf_mean, env.grf):  # garbage in every true-force buffer
        t.copy_(torch.full_like(t, 1e4))
    torch.testing.assert_close(env.impact_reward(), before)
    env._log_contacts()
    assert float(env._log["Metrics/impact_f2_reward"]) == pytest.approx(float((forces**2).sum(1).mean()))
    # the truths logged beside it read the true buffers (here the garbage): step mean and within-step peak
    assert float(env._log["Metrics/impact_f2_true_peak"]) == pytest.approx(2e8)
    assert float(env._log["Metrics/impact_f2_true_mean"]) == pytest.approx(2e8)
    # a provider that does not say what it estimates gets no like-for-like truth
    assert float(env._log["Metrics/impact_f2_true_like"]) == 0.0
    # one that estimates the step mean is compared with the true step mean, inside the same touchdown scope
    from quietwalk_warp.grf.critic import with_estimates

    env.grf_provider = with_estimates(lambda e: forces, "grf_mean")
    env.cfg.rewards.impact_scope = "touchdown"
    env.grf_mean.copy_(torch.tensor([[100.0, 200.0], [300.0, 400.0]]))
    env.touchdown_window.copy_(torch.tensor([[1.0, 0.0], [0.0, 1.0]]))
    torch.testing.assert_close(env.impact_reward(), -1e-5 * torch.tensor([300.0**2, 600.0**2]))
    env._log_contacts()
    assert float(env._log["Metrics/impact_f2_true_like"]) == pytest.approx((100.0**2 + 400.0**2) / 2)
    assert float(env._log["Metrics/impact_f2_reward"]) == pytest.approx((300.0**2 + 600.0**2) / 2)


@pytest.mark.slow
def test_ground_truth_cannot_leak_through_a_real_predictor():
    """The same three steps twice from one snapshot, the second time with every true-force buffer overwritten by
    garbage right after each physics step (before contacts, rewards and the predictor's histories read them): the
    impact term, fed by a shipped predictor's own provider (c1_imu: it reads the most env inputs), is unchanged."""
    from quietwalk_warp.envs.config import g1_stand
    from quietwalk_warp.envs.g1 import G1Env
    from quietwalk_warp.grf.predictor import GRFPredictor
    from quietwalk_warp.models import grf_model_path

    predictor, seen = GRFPredictor.from_checkpoint(grf_model_path("c1_imu"), "cpu").grf_provider(), []

    def provider(e):
        seen.append(predictor(e).clone())
        return seen[-1]

    env = G1Env(g1_stand(num_envs=2, device="cpu"), grf_provider=provider)
    env.impact_alpha.fill_(1e-5)
    env.reset()
    start, col, physics = env.state_dict(), list(env._reward_terms).index("impact"), env._physics_step

    def impact_terms(garbage: bool) -> torch.Tensor:
        def step_then_garbage():
            physics()
            for t in (env.grf_max, env.grf_mean, env.grf):
                t.copy_(torch.full_like(t, 1e4))

        env._physics_step = step_then_garbage if garbage else physics
        env.load_state_dict(start)
        seen.clear()
        out = []
        for _ in range(3):
            before = env.episode_sums[:, col].clone()
            env.step(torch.zeros(2, 29))
            out.append(env.episode_sums[:, col] - before)
        return torch.stack(out)

    clean = impact_terms(False)
    predicted = torch.stack(seen)  # (3, 2 worlds, 2 feet) [N]: the predictor ran once per step
    # the term is the predictor's -alpha (f_L^2 + f_R^2), per second times the control period (not the truth's)
    torch.testing.assert_close(clean, -1e-5 * predicted.square().sum(2) * env.dt)
    # the term ran (a zero would pass trivially); at the first step after a reset the torque and accelerometer
    # histories are still empty and the refreshed c1_imu predicts no force
    assert (clean[1:] < 0).all()
    dirty = impact_terms(True)
    torch.testing.assert_close(dirty, clean, rtol=0, atol=0)
    assert float(env.grf_max.max()) == 1e4  # the garbage was really there


def test_contact_velocity_term_sums_squared_touchdown_speeds():
    from types import SimpleNamespace

    from quietwalk_warp.envs.rewards import contact_velocity

    env = SimpleNamespace(touchdown_speed=torch.tensor([[0.5, 0.0], [0.3, 0.4]]))
    torch.testing.assert_close(contact_velocity(env), torch.tensor([0.25, 0.25]))


@pytest.mark.slow
def test_warm_start_copies_the_networks_but_not_the_iteration(tmp_path):
    from quietwalk_warp.rl.config import preset_tiny
    from quietwalk_warp.rl.train import Trainer

    a = Trainer(preset_tiny(num_envs=2), tmp_path / "a", quiet=True)
    a.train(1)
    a.save()
    b = Trainer(preset_tiny(num_envs=2), tmp_path / "b", quiet=True)
    b.init_from(tmp_path / "a" / "checkpoint.pt")
    pa, pb = a.runner.alg.get_policy().state_dict(), b.runner.alg.get_policy().state_dict()
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    assert b.iteration == 0 and b.init_source["iteration"] == 1
    b.save()
    c = Trainer(preset_tiny(num_envs=2), tmp_path / "c", quiet=True)
    c.load(tmp_path / "b" / "checkpoint.pt")
    assert c.init_source["path"].endswith("checkpoint.pt")  # the warm start's source survives resume
    # the optimiser: fresh by default (the configured rate), carried with optimizer=True (Adam moments and the
    # adaptive rate the run had reached)
    a.runner.alg.learning_rate = 1.234e-4
    for group in a.runner.alg.optimizer.param_groups:
        group["lr"] = 1.234e-4
    a.save()
    assert b.runner.alg.learning_rate == a.cfg.ppo.learning_rate and not b.init_source["optimizer"]
    d = Trainer(preset_tiny(num_envs=2), tmp_path / "d", quiet=True)
    d.init_from(tmp_path / "a" / "checkpoint.pt", optimizer=True)
    assert d.runner.alg.learning_rate == pytest.approx(1.234e-4) and d.init_source["optimizer"]
    sa, sd = a.runner.alg.optimizer.state_dict()["state"], d.runner.alg.optimizer.state_dict()["state"]
    assert sa.keys() == sd.keys() and all(torch.equal(sa[i]["exp_avg"], sd[i]["exp_avg"]) for i in sa)


def test_the_quiet_curriculum_opens_its_stages_on_schedule_whatever_the_tracking():
    from types import SimpleNamespace

    from quietwalk_warp.rl.curriculum import Curriculum

    footwear, weights = [], {}
    env = SimpleNamespace(cfg=SimpleNamespace(commands=SimpleNamespace(), rewards=SimpleNamespace(impact_alpha=0.0)),
                          impact_alpha=torch.zeros(2), set_footwear=footwear.append,
                          set_reward_weight=weights.__setitem__)  # fmt: skip
    cur = Curriculum(preset_g1_quiet(8, "cpu").curriculum)
    assert cur.update(0, env, 0.0) and cur.stage_name == "quiet-1" and footwear == [("barefoot",)]
    assert float(env.impact_alpha[0]) == pytest.approx(0.2 * D2_ALPHA)
    assert not cur.update(99, env, 0.9) and cur.stage_name == "quiet-1"  # not before its iteration
    assert cur.update(100, env, 0.3) and cur.stage_name == "quiet-2"  # low tracking does not hold it back
    assert env.cfg.rewards.impact_alpha == pytest.approx(0.5 * D2_ALPHA)
    assert cur.update(400, env, 0.3) and cur.stage_name == "all-footwear"  # both late stages at once, in order
    assert [(e["stage"], e["iteration"]) for e in cur.entered][-2:] == [("shoes", 400), ("all-footwear", 400)]
    assert footwear[-2:] == [("barefoot", "skate_shoe", "sneaker"), ("barefoot", "skate_shoe", "sneaker", "high_heel")]
    assert float(env.impact_alpha[1]) == pytest.approx(D2_ALPHA) and weights == {}


def test_d1_shoes_wait_for_their_gap_after_the_fast_stage():
    """after_previous: at iteration 1,125 the windowed gate opened both of D1's late stages at once (the shoes' 600
    had long passed); now the shoes wait 300 iterations in the fast stage, also across a resume."""
    from types import SimpleNamespace

    from quietwalk_warp.rl.config import preset_g1_flat
    from quietwalk_warp.rl.curriculum import Curriculum

    footwear = []
    env = SimpleNamespace(cfg=SimpleNamespace(commands=SimpleNamespace(), rewards=SimpleNamespace(impact_alpha=0.0)),
                          impact_alpha=torch.zeros(2), set_footwear=footwear.append,
                          set_reward_weight=lambda *a: None)  # fmt: skip
    stages = preset_g1_flat(8, "cpu").curriculum
    cur = Curriculum(stages)
    assert cur.update(0, env, 0.0) and cur.stage_name == "walk"
    assert cur.update(1125, env, 0.8) and cur.stage_name == "fast" and footwear == []
    assert not cur.update(1424, env, 0.8) and cur.stage_name == "fast"
    resumed = Curriculum(stages)
    resumed.load_state_dict(cur.state_dict(), env)
    assert not resumed.update(1424, env, 0.8) and resumed.update(1425, env, 0.8) and resumed.stage_name == "footwear"
    assert footwear[-1] == ("barefoot", "skate_shoe", "sneaker", "high_heel")
    bad = preset_g1_flat(8, "cpu")
    bad.curriculum[2].after_previous = -1
    with pytest.raises(ValueError, match="after_previous"):
        bad.validate()


@pytest.mark.slow
def test_the_quiet_curriculum_enters_its_stages_in_training_and_survives_resume(tmp_path):
    """quiet_stages (alpha and the contact-velocity weight both staged) on the tiny config, one stage per iteration:
    alpha, the reward weight and the footwear the worlds wear or wait for follow the stages, and a run resumed from
    its checkpoint is in the same stage with the same env settings and enters the next stage on schedule."""
    from quietwalk_warp.rl.config import ALL_FOOTWEAR, preset_tiny, quiet_stages
    from quietwalk_warp.rl.train import Trainer

    def config():
        cfg = preset_tiny(num_envs=4)
        cfg.curriculum = quiet_stages(alpha=1e-5, contact_velocity=-50.0)
        for i, s in enumerate(cfg.curriculum):
            s.start_iteration, s.min_tracking = i, None
        return cfg

    def settings(t):
        env = t.env
        target = [env.sim._pending.get(w, env.footwear[w]) for w in range(env.num_envs)]  # worn, or at next reset
        return (t.curriculum.stage_name, float(env.impact_alpha.max()), float(env.impact_alpha.min()),
                env.cfg.rewards.weights.get("contact_velocity"), "contact_velocity" in env._reward_terms, target)

    a = Trainer(config(), tmp_path / "a", quiet=True)
    assert settings(a) == ("quiet-1", pytest.approx(2e-6), pytest.approx(2e-6), -10.0, True, ["barefoot"] * 4)
    a.train(2)
    shoes = ("shoes", pytest.approx(1e-5), pytest.approx(1e-5), -50.0, True,
             ["barefoot", "skate_shoe", "sneaker", "barefoot"])  # fmt: skip
    assert settings(a) == shoes
    a.save()
    b = Trainer(config(), tmp_path / "b", quiet=True)
    b.load(tmp_path / "a" / "checkpoint.pt")
    assert b.iteration == 2 and settings(b) == shoes
    b.train(1)
    assert settings(b)[0] == "all-footwear" and settings(b)[-1] == list(ALL_FOOTWEAR)
    assert [r["stage"] for r in b.history] == ["quiet-2", "shoes", "all-footwear"]
    entered = [(e["stage"], e["iteration"]) for e in b.curriculum.entered]  # the curriculum history, kept on resume
    assert entered == [("quiet-1", 0), ("quiet-2", 1), ("shoes", 2), ("all-footwear", 3)]


def test_train_feeds_the_predictors_peak_where_it_has_the_head(tmp_path, capsys):
    """auto: a model with the head (shipped c1) feeds its peak, a step-mean model (shipped c1_tau) its mean; asking
    a head-less model for its peak is a one-line error before any env is built."""
    from quietwalk_warp.cli import main

    head = ["train", "--preset", "g1-quiet", "--device", "cpu", "--num-envs", "4", "--dry-run", "--grf-predictor", "c1"]
    assert main([*head, "--run-dir", str(tmp_path / "p")]) == 0
    assert "(peak force)" in capsys.readouterr().err
    base = [*head[:-1], "c1_tau"]
    assert main([*base, "--run-dir", str(tmp_path / "a")]) == 0
    assert "(mean force)" in capsys.readouterr().err
    assert main([*base, "--grf-output", "peak", "--run-dir", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "peak_head" in err[0]


def test_pessimistic_critic_is_the_members_mean_plus_kappa_std():
    from quietwalk_warp.grf.critic import pessimistic_provider

    a, b, c = (torch.tensor([[300.0, 100.0]]), torch.tensor([[500.0, 100.0]]), torch.tensor([[400.0, 100.0]]))
    critic = pessimistic_provider([lambda e: a, lambda e: b, lambda e: c], kappa=2.0)
    # members 300 / 500 / 400 N: mean 400, unbiased std 100 -> 600; where they agree (100 N) the mean alone
    torch.testing.assert_close(critic(None), torch.tensor([[600.0, 100.0]]))
    torch.testing.assert_close(pessimistic_provider([lambda e: a, lambda e: b], kappa=0.0)(None), (a + b) / 2)
    # members that estimate the same truth make a critic of that truth; mixed or unknown: none claimed
    from quietwalk_warp.grf.critic import with_estimates

    peaks = [with_estimates(lambda e: a, "grf_max"), with_estimates(lambda e: b, "grf_max")]
    assert pessimistic_provider(peaks).estimates == "grf_max"
    assert not hasattr(pessimistic_provider([peaks[0], lambda e: b]), "estimates")
    with pytest.raises(ValueError, match="2 members"):
        pessimistic_provider([lambda e: a])
    with pytest.raises(ValueError, match="kappa"):
        pessimistic_provider([lambda e: a, lambda e: b], kappa=-1.0)


def test_momentum_floor_raises_an_under_reading_critic_to_the_imu_total():
    from types import SimpleNamespace

    import numpy as np

    from quietwalk_warp.grf.critic import momentum_floor_provider, with_estimates

    # two worlds at rest (pelvis upright: specific force +g), 30 / 31 kg: the floor is 30 kg x 9.81 = 294.3 N
    env = SimpleNamespace(sim=SimpleNamespace(world_mass=np.array([30.0, 31.0])),
                          imu_acc=torch.tensor([[0.0, 0.0, 9.81]] * 2),
                          projected_gravity=torch.tensor([[0.0, 0.0, -1.0]] * 2),
                          grf_mean=torch.full((2, 2), float("nan")))  # the truth: never read
    reads = torch.tensor([[90.0, 10.0], [250.0, 150.0]])  # world 0 under-reads (100 N), world 1 over (400 N)
    floored = momentum_floor_provider(with_estimates(lambda e: reads, "grf_mean"))(env)
    total = 30.0 * 9.81
    torch.testing.assert_close(floored[0], torch.tensor([91.0 / 102.0, 11.0 / 102.0]) * total)  # the critic's split
    torch.testing.assert_close(floored[1], reads[1])  # at or above the floor: unchanged
    assert torch.isfinite(floored).all()
    # a critic reading nothing at all: the weight split evenly; in free fall (specific force 0) no floor
    zero = momentum_floor_provider(lambda e: torch.zeros(2, 2))
    torch.testing.assert_close(zero(env)[0], torch.full((2,), total / 2))
    env.imu_acc = torch.zeros(2, 3)
    torch.testing.assert_close(zero(env), torch.zeros(2, 2))
    with pytest.raises(ValueError, match="step-mean"):
        momentum_floor_provider(with_estimates(lambda e: reads, "grf_max"))


def test_peak_floor_keeps_each_foot_at_least_its_floored_step_mean():
    from types import SimpleNamespace

    import numpy as np

    from quietwalk_warp.grf.critic import HEADS, peak_floor_provider, with_estimates

    env = SimpleNamespace(sim=SimpleNamespace(world_mass=np.array([30.0, 30.0])),
                          imu_acc=torch.tensor([[0.0, 0.0, 9.81]] * 2),
                          projected_gravity=torch.tensor([[0.0, 0.0, -1.0]] * 2),
                          grf_max=torch.full((2, 2), float("nan")))  # the truth: never read
    total = 30.0 * 9.81
    # world 0: the peak head reads a landing below the body weight the mean head (floored) says the feet carry;
    # world 1: a landing spike above every mean: passed unchanged
    peak = torch.tensor([[20.0, 5.0], [700.0, 40.0]])
    mean = torch.tensor([[100.0, 0.0], [250.0, 60.0]])  # world 0 under-reads: floored to its split of 294.3 N
    critic = peak_floor_provider(with_estimates(lambda e: torch.stack([mean, peak], -1), HEADS))
    assert critic.estimates == "grf_max"
    out = critic(env)
    split = torch.tensor([101.0, 1.0]) / 102.0 * total
    torch.testing.assert_close(out[0], torch.maximum(peak[0], split))
    torch.testing.assert_close(out[1], torch.tensor([700.0, 60.0]))
    assert (out >= peak).all() and torch.isfinite(out).all()
    with pytest.raises(ValueError, match="expected a two-head provider"):
        peak_floor_provider(with_estimates(lambda e: peak, "grf_max"))


@pytest.mark.slow
def test_a_two_head_critic_runs_each_model_once_a_step(monkeypatch):
    """The floored peak critic ``train --grf-output peak --grf-imu-floor`` builds reads both heads of one forward:
    the same forces as the peak head floored at the separately run, floored mean head, at one model pass a call."""
    from quietwalk_warp.envs.config import g1_stand
    from quietwalk_warp.envs.g1 import G1Env
    from quietwalk_warp.grf.critic import build_critic, momentum_floor_provider
    from quietwalk_warp.grf.model import GRFPINN
    from quietwalk_warp.grf.predictor import GRFPredictor
    from quietwalk_warp.grf.train import load_checkpoint
    from quietwalk_warp.models import grf_model_path

    critic, record = build_critic(["c1_imu"], "cpu", output="peak", imu_floor=True)
    assert record["output"] == "peak" and record["imu_floor"] and "floored" in record["how"]
    assert critic.estimates == "grf_max"
    env = G1Env(g1_stand(num_envs=2, device="cpu"))
    env.reset()
    for _ in range(3):
        env.step(torch.zeros(2, env.num_actions))
    model = load_checkpoint(grf_model_path("c1_imu"), "cpu")[0]
    peak = GRFPredictor(model, output="peak").grf_provider()(env).clone()
    mean = momentum_floor_provider(GRFPredictor(model, output="mean").grf_provider())(env)
    calls, forward = [], GRFPINN.forward

    def counted(self, *args, **kwargs):
        calls.append(1)
        return forward(self, *args, **kwargs)

    monkeypatch.setattr(GRFPINN, "forward", counted)
    torch.testing.assert_close(critic(env), torch.maximum(peak, mean), rtol=1e-5, atol=1e-3)
    assert len(calls) == 1


def test_overshoot_critic_reads_the_peak_above_the_floored_step_mean():
    from types import SimpleNamespace

    import numpy as np

    from quietwalk_warp.grf.critic import HEADS, overshoot_provider, with_estimates

    env = SimpleNamespace(sim=SimpleNamespace(world_mass=np.array([30.0, 30.0])),
                          imu_acc=torch.tensor([[0.0, 0.0, 9.81]] * 2),
                          projected_gravity=torch.tensor([[0.0, 0.0, -1.0]] * 2),
                          grf_max=torch.full((2, 2), float("nan")), grf_mean=torch.full((2, 2), float("nan")))
    total = 30.0 * 9.81
    # world 0: loaded single stance, peak ~ mean on the left, the right in the air; world 1: a landing spike on the
    # left (its step mean under-reads the body weight: floored), the right's peak below its mean reads 0
    peak = torch.tensor([[300.0, 0.0], [500.0, 50.0]])
    mean = torch.tensor([[295.0, 0.0], [60.0, 80.0]])  # world 0 carries its weight: unfloored
    heads = with_estimates(lambda e: torch.stack([mean, peak], -1), HEADS)
    critic = overshoot_provider(heads)
    assert critic.estimates == "grf_overshoot"
    out = critic(env)
    floored = torch.tensor([61.0, 81.0]) / 142.0 * total  # world 1's mean scaled to the IMU total, its split kept
    torch.testing.assert_close(out[0], torch.tensor([5.0, 0.0]))
    torch.testing.assert_close(out[1], (peak[1] - floored).clamp_min(0.0))
    assert float(out[1, 1]) == 0.0 and (out >= 0).all()
    raw = overshoot_provider(heads, imu_floor=False)(env)  # no floor: peak - mean
    torch.testing.assert_close(raw, (peak - mean).clamp_min(0.0))
    with pytest.raises(ValueError, match="expected a two-head provider"):
        overshoot_provider(with_estimates(lambda e: mean, "grf_mean"))


def test_the_env_logs_an_overshoot_critic_against_the_true_overshoot():
    from quietwalk_warp.envs.config import g1_stand
    from quietwalk_warp.envs.g1 import G1Env
    from quietwalk_warp.grf.critic import with_estimates

    forces = torch.tensor([[30.0, 0.0], [0.0, 200.0]])
    env = G1Env(g1_stand(num_envs=2, device="cpu"), grf_provider=with_estimates(lambda e: forces, "grf_overshoot"))
    env.impact_alpha.fill_(1e-5)
    env.step(torch.zeros(2, 29))
    env.grf_max.copy_(torch.tensor([[400.0, 0.0], [100.0, 500.0]]))
    env.grf_mean.copy_(torch.tensor([[350.0, 0.0], [120.0, 200.0]]))  # a mean above its peak reads 0, not < 0
    torch.testing.assert_close(env.grf_overshoot, torch.tensor([[50.0, 0.0], [0.0, 300.0]]))
    torch.testing.assert_close(env.impact_reward(), -1e-5 * (forces**2).sum(1))
    env._log_contacts()
    assert float(env._log["Metrics/impact_f2_true_like"]) == pytest.approx((50.0**2 + 300.0**2) / 2)


def test_train_takes_several_predictors_as_one_critic(tmp_path, capsys):
    from quietwalk_warp.cli import main

    base = ["train", "--preset", "tiny", "--device", "cpu", "--num-envs", "2", "--run-dir", str(tmp_path), "--dry-run"]
    assert main([*base, "--grf-predictor", "c1", "c1_imu", "--grf-kappa", "0.5"]) == 0
    assert "c1 + c1_imu (mean + 0.5 std) (peak force)" in capsys.readouterr().err
    # c1_tau has no landing-peak head: mixed heads need --grf-output mean
    assert main([*base, "--grf-predictor", "c1", "c1_tau"]) == 2
    assert "landing-peak head" in capsys.readouterr().err
    assert main([*base, "--grf-predictor", "c1", "c1_tau", "--grf-output", "mean"]) == 0
    capsys.readouterr()
    assert main([*base, "--grf-predictor", "c1_imu", "--grf-output", "mean", "--grf-imu-floor"]) == 0
    assert "floored at the IMU's momentum balance (mean force)" in capsys.readouterr().err
    # c1_imu's auto output is its peak head: each foot at least its floored step mean
    assert main([*base, "--grf-predictor", "c1_imu", "--grf-imu-floor"]) == 0
    assert "at least its step mean floored at the IMU's momentum balance (peak force)" in capsys.readouterr().err
    assert main([*base, "--grf-predictor", "c1_tau", "--grf-output", "mean", "--grf-imu-floor"]) == 0
    capsys.readouterr()
    # the landing transient alone: the peak head above the (floored) step mean; a model without the head cannot
    assert main([*base, "--grf-predictor", "c1_imu", "--grf-output", "overshoot", "--grf-imu-floor"]) == 0
    err = capsys.readouterr().err
    assert "its peak above its step mean floored at the IMU's momentum balance (overshoot force)" in err
    assert main([*base, "--grf-predictor", "c1_tau", "--grf-output", "overshoot"]) == 2
    assert "c1_tau has none" in capsys.readouterr().err


def test_the_contact_velocity_weight_scales_its_stages_alone(tmp_path, capsys):
    from quietwalk_warp.cli import main
    from quietwalk_warp.rl.config import D2_CONTACT_VELOCITY, with_contact_velocity

    base = preset_g1_contact_velocity(8, "cpu")
    cfg = with_contact_velocity(preset_g1_contact_velocity(8, "cpu"), -20.0)
    got = [s.reward_weights.get("contact_velocity") for s in cfg.curriculum]
    want = [s.reward_weights.get("contact_velocity") for s in base.curriculum]
    assert got == pytest.approx([w * -20.0 / D2_CONTACT_VELOCITY for w in want]) and min(got) == pytest.approx(-20.0)
    for s in cfg.curriculum:
        s.reward_weights.pop("contact_velocity")
    for s in base.curriculum:
        s.reward_weights.pop("contact_velocity")
    assert cfg.to_dict() == base.to_dict()  # stages, seed, footwear: the same
    with pytest.raises(ValueError, match="no contact-velocity term"):
        with_contact_velocity(preset_g1_quiet(8, "cpu"), -20.0)
    with pytest.raises(ValueError, match="weight < 0"):
        with_contact_velocity(preset_g1_contact_velocity(8, "cpu"), 5.0)
    args = ["train", "--preset", "g1-contact-velocity", "--num-envs", "2", "--device", "cpu", "--dry-run",
            "--run-dir", str(tmp_path / "r"), "--contact-velocity", "-20"]  # fmt: skip
    assert main(args) == 0
