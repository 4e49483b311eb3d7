"""GRF PINN end to end on synthetic data: training lowers the loss and beats a mean predictor on held-out sessions;
checkpoints round-trip and resume; the frozen predictor equals the model; losses and ablations; CLI smoke."""

import argparse
import json

import numpy as np
import pytest
import torch
from quietwalk_warp.robot import DEFAULT_POSE

from quietwalk_warp.grf.data import load_dataset
from quietwalk_warp.grf.evaluate import evaluate_checkpoint, grf_metrics
from quietwalk_warp.grf.losses import ABLATIONS, LossConfig, LossWeights, ablation_weights, grf_pinn_loss
from quietwalk_warp.grf.model import GRFModelConfig, GRFOutput
from quietwalk_warp.grf.predictor import GRFPredictor
from quietwalk_warp.grf.synthetic import write_synthetic_dataset
from quietwalk_warp.grf.train import GRFTrainConfig, load_checkpoint, train_grf
from quietwalk_warp.grf.windows import WindowSet
from quietwalk_warp.io import safe_torch_load

TINY_MODEL = {"dynamics_hidden": (8,), "potential_hidden": (8,), "sequence_hidden": 32}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _config(**kw) -> GRFTrainConfig:
    base = {"epochs": 4, "batch_size": 64, "steps_per_epoch": 10, "label": "grf", "model": GRFModelConfig(**TINY_MODEL)}
    return GRFTrainConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def dataset_path(tmp_path_factory):
    return write_synthetic_dataset(tmp_path_factory.mktemp("grf") / "synth.h5", num_sessions=6, num_test_sessions=4,
                                   steps=200, seed=1)  # fmt: skip


@pytest.fixture(scope="module")
def trained(dataset_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    result = train_grf(dataset_path, out, _config(), log=None)
    return out, result


def test_training_lowers_loss_and_beats_mean_predictor(dataset_path, trained):
    out, result = trained
    first, last = result.history[0]["train"]["loss"], result.history[-1]["train"]["loss"]
    assert last < 0.6 * first
    assert result.history[-1]["val"]["loss"] < result.history[0]["val"]["loss"]
    res = evaluate_checkpoint(out / "best.pt", dataset_path)
    ds = load_dataset(dataset_path)
    train_mean = np.concatenate([s.arrays["grf"] for s in ds.sessions if s.meta["split"] != "test"]).mean(0)
    mean_pred = grf_metrics(np.broadcast_to(train_mean, res.target.shape), res.target)
    for foot in ("left", "right"):
        assert res.overall[foot]["r2"] > 0.0  # better than the held-out mean itself
        assert res.overall[foot]["rmse"] < 0.9 * mean_pred[foot]["rmse"]
        assert res.overall[foot]["n"] == 4 * (200 - 6 + 1)
    assert set(res.per_mode) == {"forward", "lateral", "backward", "turn"}
    assert (res.pred >= 0).all()  # hard clamp at evaluation


def test_checkpoint_contents_and_round_trip(dataset_path, trained):
    out, result = trained
    model, ckpt = load_checkpoint(out / "best.pt")
    assert ckpt["epoch"] == result.best_epoch
    vals = [h["val"]["loss"] for h in result.history]
    assert ckpt["epoch"] == int(np.argmin(vals))
    assert GRFTrainConfig.from_dict(ckpt["config"]) == _config()
    assert set(ckpt["stats"]) == {"feature_mean", "feature_std", "force_mean", "force_std"}
    assert ckpt["git"] and ckpt["dls_damping"] > 0 and ckpt["dataset"]["test_sessions"]
    ds = load_dataset(dataset_path)
    windows = WindowSet([s for s in ds.sessions if s.meta["split"] == "test"], history=6, label="grf")
    batch = windows.gather(torch.arange(0, len(windows), 97))["features"]
    again, _ = load_checkpoint(out)  # a run folder loads its best.pt
    with torch.no_grad():
        a = model(batch).force
        b = again(batch).force
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert json.loads((out / "config.json").read_text())["epochs"] == 4


def test_resume_continues_identically(dataset_path, tmp_path):
    cfg = _config(epochs=3, steps_per_epoch=3)
    full = train_grf(dataset_path, tmp_path / "full", cfg, log=None)
    train_grf(dataset_path, tmp_path / "part", _config(epochs=2, steps_per_epoch=3), log=None)
    logs = []
    resumed = train_grf(dataset_path, tmp_path / "part", cfg, log=logs.append)
    assert "resuming" in logs[0] and len(resumed.history) == 3
    assert resumed.history[-1]["train"]["loss"] == pytest.approx(full.history[-1]["train"]["loss"], rel=1e-5)
    with pytest.raises(ValueError, match="different config"):
        train_grf(dataset_path, tmp_path / "part", _config(epochs=3, steps_per_epoch=3, lr=5e-4), log=None)
    # a run saved before a config field existed (here: model.torque_input) resumes with that field's default
    last = safe_torch_load(tmp_path / "part" / "last.pt")  # a resumable checkpoint loads without unpickling code
    del last["config"]["model"]["torque_input"]
    torch.save(last, tmp_path / "part" / "last.pt")
    assert len(train_grf(dataset_path, tmp_path / "part", _config(epochs=4, steps_per_epoch=3), log=None).history) == 4


def test_learning_rate_anneals_over_the_last_epochs(dataset_path, tmp_path):
    from quietwalk_warp.grf.train import learning_rate

    constant = _config(epochs=10)
    assert [learning_rate(constant, e) for e in range(10)] == [constant.lr] * 10
    cfg = _config(epochs=10, lr_decay_epochs=4, lr_min=1e-5)
    rates = [learning_rate(cfg, e) for e in range(10)]
    assert rates[:6] == [cfg.lr] * 6 and rates[-1] == pytest.approx(1e-5)
    assert all(a > b for a, b in zip(rates[5:], rates[6:])), rates  # strictly falling over the last 4 epochs
    for bad, match in (({"lr_decay_epochs": 11}, "lr_decay_epochs"), ({"lr_min": 1.0}, "lr_min")):
        with pytest.raises(ValueError, match=match):
            _config(epochs=10, **bad)
    # a constant-rate run resumed with an annealed tail: allowed, and the tail's rates are what was asked
    train_grf(dataset_path, tmp_path / "run", _config(epochs=2, steps_per_epoch=2), log=None)
    tail = _config(epochs=4, steps_per_epoch=2, lr_decay_epochs=2)
    history = train_grf(dataset_path, tmp_path / "run", tail, log=None).history
    assert [h["lr"] for h in history[2:]] == pytest.approx([learning_rate(tail, 2), learning_rate(tail, 3)])
    assert history[-1]["lr"] == pytest.approx(tail.lr_min)


def test_predictor_matches_model_and_keeps_shapes(dataset_path, trained):
    out, _ = trained
    predictor = GRFPredictor.from_checkpoint(out / "best.pt", "cpu")
    ds = load_dataset(dataset_path)
    windows = WindowSet(ds.sessions[-2:], history=6, label="grf")
    history = windows.gather(torch.arange(16))["features"]
    got = predictor.predict(history)
    model, _ = load_checkpoint(out / "best.pt")
    with torch.no_grad():
        expected = model(history, last_only=True).force[:, -1]
        full = model(history).force[:, -1]  # all frames: the last frame is the same
    assert got.shape == (16, 2)
    torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-4)
    torch.testing.assert_close(full, expected, rtol=1e-5, atol=1e-4)
    assert not any(p.requires_grad for p in predictor.model.parameters())
    with pytest.raises(ValueError, match="fixed shapes"):
        predictor.predict(history[:8])
    with pytest.raises(ValueError, match="history must be"):
        predictor.predict(history[:, :5])


def _fake_output(force, tau_c, jac):
    return GRFOutput(force=force, tau_c=tau_c, jacobian=jac, tau_eff=torch.zeros_like(tau_c))


def test_loss_terms_follow_the_paper():
    torch.manual_seed(0)
    B, H, n = 3, 6, 29
    jac = torch.randn(B, H, 2, n) * 0.1
    force = 50 + torch.rand(B, H, 2) * 300  # left foot in stance (> the 20 N contact threshold)
    tau_c = torch.einsum("bhfn,bhf->bhn", jac, force)  # exactly J^T f: L_dyn = 0
    target = force.clone()
    target[:, :, 1] = 0.0  # right foot in swing
    mean, std, eff = torch.tensor([150.0, 150.0]), torch.tensor([100.0, 100.0]), torch.full((n,), 50.0)
    cfg = LossConfig(weights=LossWeights(grf=1, dyn=1, swing=1, smooth=1))
    total, t = grf_pinn_loss(_fake_output(force, tau_c, jac), target, force_mean=mean, force_std=std,
                             effort_limit=eff, config=cfg)  # fmt: skip
    assert float(t["dyn"]) == pytest.approx(0.0, abs=1e-10)
    expected_grf = ((force[..., 1] / 100.0) ** 2).mean()
    assert float(t["grf"]) == pytest.approx(float(expected_grf), rel=1e-5)
    assert float(t["swing"]) == pytest.approx(float(expected_grf), rel=1e-5)  # (f~ - 0~) = f / sigma in swing
    smooth = ((force[:, 1:] - force[:, :-1]) / 100.0).square().sum(-1).mean()
    assert float(t["smooth"]) == pytest.approx(float(smooth), rel=1e-5)
    assert float(total) == pytest.approx(sum(float(v) for v in t.values()), rel=1e-5)
    raw = LossConfig(weights=LossWeights(smooth=1), normalise_smooth=False)
    _, t2 = grf_pinn_loss(_fake_output(force, tau_c, jac), target, force_mean=mean, force_std=std,
                          effort_limit=eff, config=raw)  # fmt: skip
    assert float(t2["smooth"]) == pytest.approx(float(smooth) * 1e4, rel=1e-5)  # paper units: N^2
    _, t1 = grf_pinn_loss(_fake_output(force[:, :1], tau_c[:, :1], jac[:, :1]), target[:, :1], force_mean=mean,
                          force_std=std, effort_limit=eff, config=cfg)  # fmt: skip
    assert float(t1["smooth"]) == 0.0  # single-step input


def test_ablation_configs_drop_one_term_each():
    base = LossWeights(grf=1.0, dyn=2.0, swing=3.0, smooth=4.0)
    dropped = {name: [k for k in ("grf", "dyn", "swing", "smooth") if getattr(ablation_weights(name, base), k) == 0]
               for name in ABLATIONS}  # fmt: skip
    assert dropped == {"C1": [], "C2": ["grf"], "C3": ["dyn"], "C4": ["swing"], "C5": ["smooth"]}
    with pytest.raises(ValueError, match="C9"):
        ablation_weights("C9")
    with pytest.raises(ValueError, match="LossWeights.dyn"):
        LossWeights(dyn=-1.0)
    with pytest.raises(ValueError, match="GRFTrainConfig.label"):
        GRFTrainConfig(label="force")
    with pytest.raises(ValueError, match="GRFModelConfig.sequence_net"):
        GRFModelConfig(sequence_net="lstm")
    with pytest.raises(ValueError, match="unknown field"):
        GRFTrainConfig.from_dict({"epochs": 3, "lerning_rate": 1.0})


def test_cli_ablation_train_eval_plots(tmp_path, capsys):
    from quietwalk_warp.grf.commands import register

    parser = argparse.ArgumentParser(prog="quietwalk")
    register(parser.add_subparsers(dest="command"))
    data = tmp_path / "d.h5"
    def run(*argv):
        return parser.parse_args([str(a) for a in argv]).func(parser.parse_args([str(a) for a in argv]))
    assert run("grf-synth", data, "--sessions", 4, "--test-sessions", 2, "--steps", 80) == 0
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"model": TINY_MODEL, "label": "grf"}))
    out = tmp_path / "abl"
    assert run("train-grf", data, "--out", out, "--epochs", 1, "--steps-per-epoch", 2, "--batch-size", 32,
               "--config", cfg, "--ablation") == 0  # fmt: skip
    text = capsys.readouterr().out
    for name in ("C1 (full)", "C2 (-grf)", "C3 (-dyn)", "C4 (-swing)", "C5 (-smooth)"):
        assert name in text
    assert run("eval-grf", out, data, "--plots", tmp_path / "plots", "--json", tmp_path / "m.json") == 0
    text = capsys.readouterr().out
    assert "L RMSE" in text and "C5 (-smooth)" in text
    assert len(list((tmp_path / "plots").glob("*.png"))) == 2 + 5  # 2 test sessions + 5 scatter plots
    assert set(json.loads((tmp_path / "m.json").read_text())) == set(ABLATIONS)
    assert run("eval-grf", out / "C1", data, "--no-per-mode", "--mass-check", "--json", tmp_path / "c1.json") == 0
    assert "learned M(q) vs newton.eval_mass_matrix" in capsys.readouterr().out
    check = json.loads((tmp_path / "c1.json").read_text())["C1"]["mass_matrix"]
    assert 0 < check["learned_rel_frobenius_mean"] and 0 < check["nominal_rel_frobenius_mean"] < 0.5
    # --variants: a subset of the configs (parallel processes can share one --out); bad names are refused
    part = tmp_path / "part"
    assert run("train-grf", data, "--out", part, "--epochs", 1, "--steps-per-epoch", 1, "--batch-size", 32,
               "--config", cfg, "--ablation", "--variants", "c3") == 0  # fmt: skip
    assert sorted(p.name for p in part.iterdir()) == ["C3"]
    for bad in (["--ablation", "--variants", "C3,C9"], ["--variants", "C3"]):
        with pytest.raises(ValueError, match="--variants"):
            run("train-grf", data, "--out", part, "--epochs", 1, "--config", cfg, *bad)


def test_predictor_as_env_grf_provider(trained):
    out, _ = trained
    predictor = GRFPredictor.from_checkpoint(out, "cpu")

    class FakeEnv:  # G1Env's contract: proprio_history (N, H, 93), updated in place every step
        proprio_history = torch.zeros(3, 6, 93)

    env = FakeEnv()
    env.proprio_history[..., 29 + 29 + 29 + 3 + 2] = -1.0  # upright projected gravity
    env.proprio_history[..., :29] = torch.as_tensor(DEFAULT_POSE)
    forces = predictor.grf_provider()(env)
    assert forces.shape == (3, 2) and torch.isfinite(forces).all() and (forces >= 0).all()


def test_predictor_inside_inference_mode(trained):
    out, _ = trained
    predictor = GRFPredictor.from_checkpoint(out, "cpu")
    history = torch.zeros(4, 6, 93)
    history[..., 92] = -1.0
    expected = predictor.predict(history).clone()
    with torch.inference_mode():
        got = predictor.predict(history)  # ordinary tensor, inference mode (rsl-rl rollouts)
        inference_history = history.clone()  # an inference tensor
    torch.testing.assert_close(got, expected)
    torch.testing.assert_close(predictor.predict(inference_history), expected)




@pytest.fixture(scope="module")
def trained_cuda(dataset_path, tmp_path_factory):
    """A tiny model trained on cuda:0 (the GPU machine's Warp has no CPU kernel compiler)."""
    out = tmp_path_factory.mktemp("run_cuda")
    train_grf(dataset_path, out, _config(device="cuda:0"), log=None)
    return out


@pytest.mark.gpu
def test_predictor_cuda_graph_matches_eager(trained_cuda):
    out = trained_cuda
    eager = GRFPredictor.from_checkpoint(out, "cuda:0", use_cuda_graph=False)
    graph = GRFPredictor.from_checkpoint(out, "cuda:0")
    buffer = torch.randn(64, 6, 93, device="cuda:0") * 0.1
    buffer[..., 90:93] = torch.tensor([0.0, 0.0, -1.0], device="cuda:0")
    torch.testing.assert_close(graph.predict(buffer), eager.predict(buffer), rtol=1e-4, atol=1e-3)
    buffer[..., :29] += 0.05  # in-place update, as the env does: the graph reads the same memory
    torch.testing.assert_close(graph.predict(buffer), eager.predict(buffer), rtol=1e-4, atol=1e-3)
    with pytest.raises(ValueError, match="same buffer"):
        graph.predict(buffer.clone())
    with torch.inference_mode():  # rsl-rl rollouts: the env buffer is updated in place inside inference mode
        buffer[..., :29] -= 0.02
        torch.testing.assert_close(graph.predict(buffer), eager.predict(buffer), rtol=1e-4, atol=1e-3)
    copying = GRFPredictor.from_checkpoint(out, "cuda:0")
    with torch.inference_mode():
        frozen = buffer.clone()  # inference tensors are copied into a private graph buffer, never aliased
    torch.testing.assert_close(copying.predict(frozen), eager.predict(buffer), rtol=1e-4, atol=1e-3)
    with torch.inference_mode():
        frozen2 = buffer.clone() + 0.01
    torch.testing.assert_close(copying.predict(frozen2), eager.predict(buffer + 0.01), rtol=1e-4, atol=1e-3)


def test_predictor_falls_back_to_eager_when_compiling_fails(trained, monkeypatch):
    """A torch.compile failure (a Triton bug on one toolchain) warns and runs eagerly; it never stops."""
    out, _ = trained

    def broken(fn, **kwargs):
        def compiled(*args):
            raise RuntimeError("PassManager::run failed\nmore detail")
        return compiled

    eager = GRFPredictor.from_checkpoint(out, "cpu")
    monkeypatch.setattr(torch, "compile", broken)
    fallback = GRFPredictor.from_checkpoint(out, "cpu", compile=True)
    history = torch.randn(8, 6, 93, generator=torch.Generator().manual_seed(4)) * 0.1
    history[..., 90:93] = torch.tensor([0.0, 0.0, -1.0])
    with pytest.warns(RuntimeWarning, match="torch.compile failed.*PassManager"):
        got = fallback.predict(history)
    assert not fallback.compile
    torch.testing.assert_close(got, eager.predict(history))
    torch.testing.assert_close(fallback.predict(history + 0.01), eager.predict(history + 0.01))


def test_compiled_predictor_matches_eager(trained):
    """torch.compile of the predictor's forward (graph breaks around the Warp kernels) gives the eager forces."""
    out, _ = trained
    eager = GRFPredictor.from_checkpoint(out, "cpu")
    compiled = GRFPredictor.from_checkpoint(out, "cpu", compile=True)
    history = torch.randn(8, 6, 93, generator=torch.Generator().manual_seed(3)) * 0.1
    history[..., 90:93] = torch.tensor([0.0, 0.0, -1.0])
    torch.testing.assert_close(compiled.predict(history), eager.predict(history), rtol=1e-4, atol=1e-3)
    assert compiled.compile and not eager.compile


@pytest.mark.gpu
def test_compiled_predictor_cuda_graph_matches_eager(trained_cuda):
    out = trained_cuda
    eager = GRFPredictor.from_checkpoint(out, "cuda:0", use_cuda_graph=False)
    compiled = GRFPredictor.from_checkpoint(out, "cuda:0", compile=True)
    buffer = torch.randn(64, 6, 93, device="cuda:0") * 0.1
    buffer[..., 90:93] = torch.tensor([0.0, 0.0, -1.0], device="cuda:0")
    torch.testing.assert_close(compiled.predict(buffer), eager.predict(buffer), rtol=1e-4, atol=1e-3)
    buffer[..., :29] += 0.05
    torch.testing.assert_close(compiled.predict(buffer), eager.predict(buffer), rtol=1e-4, atol=1e-3)


@pytest.mark.parametrize("inputs", [{"torque_input": True}, {"extra_inputs": ("tau_mean", "imu_acc")},
                                    {"extra_inputs": ("tau_mean", "imu_acc"), "contact_model": "wrench"}],
                         ids=["tau", "tau_mean+imu_acc", "tau_mean+imu_acc+wrench"])
def test_input_aware_model_trains_and_plugs_into_the_env(dataset_path, tmp_path, inputs):
    """torque_input / extra_inputs: the Sequence-Net reads [features, tau] (122 per frame) or [features, tau_mean,
    imu_acc] (125); training beats a mean predictor on the held-out sessions, windows without the field are refused by
    name, and the env provider concatenates the histories."""
    out = tmp_path / "inputs"
    model_cfg = GRFModelConfig(**TINY_MODEL, **inputs)
    width = 122 if "torque_input" in inputs else 125
    assert model_cfg.num_features == width
    train_grf(dataset_path, out, _config(model=model_cfg), log=None)
    result = evaluate_checkpoint(out / "best.pt", dataset_path, target="grf")
    ds = load_dataset(dataset_path)
    windows = WindowSet(ds.sessions[-2:], history=6, label="grf", fields=model_cfg.feature_fields)
    assert windows.features.shape[1] == width
    truth = windows.labels
    mean_rmse = float(torch.sqrt(((truth - truth.mean(0)) ** 2).mean()))
    rmse = np.mean([result.overall[f]["rmse"] for f in ("left", "right")])
    assert rmse < mean_rmse, (rmse, mean_rmse)
    session = ds.sessions[0]
    dropped = model_cfg.history_inputs[0]
    session.arrays.pop(dropped)
    with pytest.raises(Exception, match=f"'{dropped}'"):
        WindowSet([session], history=6, label="grf", fields=model_cfg.feature_fields)
    predictor = GRFPredictor.from_checkpoint(out, "cpu")

    class FakeEnv:  # G1Env's contract: proprio_history (N, H, 93), input_history (N, H, 61), updated in place
        proprio_history = torch.zeros(3, 6, 93)
        input_history = torch.zeros(3, 6, 61)

    env = FakeEnv()
    env.proprio_history[..., 29 + 29 + 29 + 3 + 2] = -1.0
    env.proprio_history[..., :29] = torch.as_tensor(DEFAULT_POSE)
    provide = predictor.grf_provider()
    assert provide.estimates == "grf_mean"  # the step-mean output: the env logs the true step mean beside it
    first = provide(env).clone()
    knee = 3 if "torque_input" in inputs else 29 + 3  # a loaded left knee (tau or tau_mean): forces follow the input
    env.input_history[..., knee] = -30.0
    with torch.inference_mode():
        second = provide(env)
    assert first.shape == second.shape == (3, 2) and torch.isfinite(second).all()
    assert not torch.equal(first, second)
    with pytest.raises(ValueError, match=str(width)):
        predictor.predict(torch.zeros(3, 6, 93))


def test_extra_inputs_are_validated():
    with pytest.raises(ValueError, match="extra_inputs: unknown"):
        GRFModelConfig(extra_inputs=("force",))
    with pytest.raises(ValueError, match="repeats"):
        GRFModelConfig(torque_input=True, extra_inputs=("tau",))


def test_warm_start_continues_from_the_trained_weights(dataset_path, trained, tmp_path):
    """init: the first epoch of a warm start is already as good as the trained model (a fresh start's is not), the
    init path is recorded, and a checkpoint of another architecture is refused by field name."""
    out, result = trained
    warm = train_grf(dataset_path, tmp_path / "warm", _config(epochs=1), init=out / "best.pt", log=None)
    cold = train_grf(dataset_path, tmp_path / "cold", _config(epochs=1), log=None)
    trained_val = min(h["val"]["loss"] for h in result.history)
    assert warm.history[0]["val"]["loss"] < 1.5 * trained_val
    assert warm.history[0]["val"]["loss"] < 0.7 * cold.history[0]["val"]["loss"]
    saved = safe_torch_load(tmp_path / "warm" / "best.pt")
    assert saved["init_from"].endswith("best.pt")
    other = _config(epochs=1)
    other.model = GRFModelConfig(**{**TINY_MODEL, "sequence_hidden": 16})
    with pytest.raises(ValueError, match="sequence_hidden"):
        train_grf(dataset_path, tmp_path / "other", other, init=out / "best.pt", log=None)


def test_warm_start_may_add_the_peak_head_and_keeps_every_trained_weight(dataset_path, trained, tmp_path):
    """A shipped predictor refreshed into the peak-head recipe: the trained Sequence-Net rows, KANs and normalisation
    load, the two new head rows keep their initialisation, so before any real step (lr 1e-12) the step-mean force is
    the trained model's and the peak lies above it; turning a field off is still refused."""
    out, _ = trained
    peak_cfg = _config(epochs=1, steps_per_epoch=1, lr=1e-12, lr_min=1e-12)
    peak_cfg.model = GRFModelConfig(**{**TINY_MODEL, "peak_head": True})
    train_grf(dataset_path, tmp_path / "peak", peak_cfg, init=out / "best.pt", log=None)
    before = GRFPredictor.from_checkpoint(out / "best.pt", use_cuda_graph=False)
    after_mean = GRFPredictor.from_checkpoint(tmp_path / "peak" / "last.pt", use_cuda_graph=False)
    after_peak = GRFPredictor.from_checkpoint(tmp_path / "peak" / "last.pt", use_cuda_graph=False, output="peak")
    history = torch.randn(5, before.history, 93, generator=torch.Generator().manual_seed(0)) * 0.05
    f0, f1, peak = before.predict(history), after_mean.predict(history), after_peak.predict(history)
    assert torch.allclose(f0, f1, atol=1e-3), (f0, f1)
    assert torch.all(peak >= f1 - 1e-4) and not torch.allclose(peak, f1)
    back = _config(epochs=1)
    with pytest.raises(ValueError, match="peak_head"):
        train_grf(dataset_path, tmp_path / "back", back, init=tmp_path / "peak" / "last.pt", log=None)


def test_cli_init_errors_name_the_problem(dataset_path, tmp_path, capsys):
    from quietwalk_warp.cli import main

    out = ["--out", str(tmp_path / "r")]
    assert main(["train-grf", str(dataset_path), *out, "--init", str(tmp_path / "nope.pt")]) == 2
    assert "--init: no GRF checkpoint" in capsys.readouterr().err
    assert main(["train-grf", str(dataset_path), *out, "--ablation", "--init", "c1"]) == 2
    assert "not with --ablation" in capsys.readouterr().err
