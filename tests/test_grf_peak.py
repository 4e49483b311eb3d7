"""The landing-peak head on synthetic data with touchdown transients: trained on grf_max it tracks the peak better
than the step-mean head does, never below the mean; the loss term, the predictor's output and the refusals."""

import pytest
import torch

from quietwalk_warp.grf.data import load_dataset
from quietwalk_warp.grf.evaluate import evaluate_checkpoint
from quietwalk_warp.grf.losses import LossConfig, grf_pinn_loss
from quietwalk_warp.grf.model import GRFModelConfig, GRFOutput
from quietwalk_warp.grf.predictor import GRFPredictor
from quietwalk_warp.grf.synthetic import write_synthetic_dataset
from quietwalk_warp.grf.train import GRFTrainConfig, load_checkpoint, train_grf
from quietwalk_warp.grf.windows import WindowSet

TINY = {"dynamics_hidden": (8,), "potential_hidden": (8,), "sequence_hidden": 32}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def peak_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("peak")
    data = write_synthetic_dataset(root / "d.h5", num_sessions=6, num_test_sessions=2, steps=160, seed=4,
                                   impact_kinematics=True)  # fmt: skip
    cfg = GRFTrainConfig(epochs=8, batch_size=64, steps_per_epoch=15, label="grf", lr=3e-3,
                         model=GRFModelConfig(**TINY, peak_head=True))  # fmt: skip
    result = train_grf(data, root / "run", cfg, log=None)
    return data, root / "run", result


def test_synthetic_peaks_exceed_the_step_force_at_touchdowns(peak_run):
    data, _, _ = peak_run
    s = load_dataset(data).sessions[0]
    excess = s.arrays["grf_max"] - s.arrays["grf"]
    assert excess.min() >= 0 and excess.max() > 100  # 250 N x stride x cadence transients
    assert (excess > 20).mean() < 0.2  # a landing lives in one or two 50 Hz steps


def test_peak_head_tracks_grf_max_better_than_the_mean_head(peak_run):
    data, run, result = peak_run
    assert result.history[-1]["train"]["peak"] < 0.5 * result.history[0]["train"]["peak"]
    assert "peak_rmse" in result.history[-1]["val"]
    res = evaluate_checkpoint(run, data)
    for foot in ("left", "right"):
        head, mean = res.peak["peak_head_vs_grf_max"][foot]["rmse"], res.peak["mean_head_vs_grf_max"][foot]["rmse"]
        assert head < 0.9 * mean, (foot, head, mean)
        assert res.peak["landing_peak_head_vs_grf_max"][foot]["n"] > 0
    model, ckpt = load_checkpoint(run)
    assert "peak_std" in ckpt["stats"]
    windows = WindowSet([s for s in load_dataset(data).sessions if s.meta["split"] == "test"], history=6, label="grf")
    batch = windows.gather(torch.arange(len(windows)))["features"]
    with torch.no_grad():
        out = model(batch, last_only=True)
    assert (out.peak >= out.force).all()
    predictor = GRFPredictor(model, output="peak")
    torch.testing.assert_close(predictor.predict(batch[:32]), out.peak[:32, 0], rtol=1e-5, atol=1e-4)
    torch.testing.assert_close(GRFPredictor(model).predict(batch[:32]), out.force[:32, 0], rtol=1e-5, atol=1e-4)
    both = GRFPredictor(model, output="both").predict(batch[:32])  # the two heads of one forward, (mean, peak) last
    assert both.shape == (32, 2, 2)
    torch.testing.assert_close(both, torch.stack([out.force, out.peak], -1)[:32, 0], rtol=1e-5, atol=1e-4)


def test_peak_loss_term_and_refusals(peak_run, tmp_path):
    force = torch.full((2, 3, 2), 100.0)
    out = GRFOutput(force=force, tau_c=torch.zeros(2, 3, 29), jacobian=torch.zeros(2, 3, 2, 29),
                    tau_eff=torch.zeros(2, 3, 29), peak=force + 30.0)  # fmt: skip
    kw = {"force_mean": torch.zeros(2), "force_std": torch.ones(2), "effort_limit": torch.ones(29),
          "config": LossConfig()}  # fmt: skip
    _, terms = grf_pinn_loss(out, force, peak_target=force + 10.0, peak_std=torch.full((2,), 10.0), **kw)
    assert float(terms["peak"]) == pytest.approx(2 * 2.0**2)  # ((30 - 10) / 10)^2 summed over the two feet
    with pytest.raises(ValueError, match="peak_target"):
        grf_pinn_loss(out, force, **kw)
    no_peak = write_synthetic_dataset(tmp_path / "old.h5", num_sessions=2, num_test_sessions=0, steps=40, seed=1)
    ds = load_dataset(no_peak)
    for s in ds.sessions:
        s.arrays.pop("grf_max")
    cfg = GRFTrainConfig(epochs=1, steps_per_epoch=1, label="grf", model=GRFModelConfig(**TINY, peak_head=True))
    with pytest.raises(ValueError, match="'grf_max'"):
        train_grf(ds, tmp_path / "r", cfg, log=None)
    model, _ = load_checkpoint("quietwalk_warp/models/grf_pinn_c1_tau.pt")  # a shipped model without the head
    for output in ("peak", "both"):
        with pytest.raises(ValueError, match="peak head"):
            GRFPredictor(model, output=output)
