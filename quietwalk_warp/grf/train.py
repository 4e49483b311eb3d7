"""Training of the GRF PINN: Adam 1e-3, 200 epochs, H = 6, best-validation checkpoint (paper Sec. IV-A).

Checkpoints (``torch.save`` dicts, written atomically) in the output folder:

* ``best.pt``: the model with the lowest validation loss so far (what deployment and ``eval-grf`` load);
* ``last.pt``: the latest epoch plus optimiser and RNG state, to resume an interrupted run;
* ``config.json`` (resolved config) and ``history.json`` (per-epoch losses).

Each checkpoint holds the config, the normalisation statistics (feature and force mean/std of the training set),
the DLS damping, the nominal mass matrix and effort limits the model was built with, the dataset's session split
and the git revision.
"""

from __future__ import annotations

import copy
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import torch

from quietwalk_warp.devices import resolve_device
from quietwalk_warp.io import CheckpointLoadError, atomic_torch_save, atomic_write_json, git_revision, safe_torch_load

from .data import LABEL_FIELDS, PEAK_FIELD, RATE_HZ, GRFDataset, load_dataset, split_sessions
from .dynamics import effort_limits, nominal_mass_matrix
from .losses import ABLATIONS, LossConfig, LossWeights, ablation_weights, grf_pinn_loss, mass_prior_loss
from .model import GRFPINN, GRFModelConfig
from .windows import WindowSet, session_pairing

CHECKPOINT_FORMAT = "quietwalk-grf-pinn"
CHECKPOINT_VERSION = 1
SELECT_BY = ("loss", "grf_rmse")
LEGACY_DEFAULTS = {"model": {"mass_anchor": False}, "loss": {"mass_prior_interpolate": 0.0}}
"""Values of config fields for checkpoints written before the field existed (where the field's default differs)."""


def upgrade_config_dict(d: dict) -> dict:
    """A checkpoint's config dict with the fields it predates filled with the values it was trained with."""
    d = dict(d)
    for section, values in LEGACY_DEFAULTS.items():
        d[section] = {**values, **d.get(section, {})}
    return d


@dataclass
class GRFTrainConfig:
    """Training run settings (paper defaults: Adam 1e-3, 200 epochs, H = 6 via ``model.history``)."""

    epochs: int = 200
    lr: float = 1e-3
    batch_size: int = 256
    seed: int = 0
    device: str = "cpu"
    label: str = "grf_insole"
    """Target field: "grf_insole" (insole measurement, as the paper's labels) or "grf" (simulator truth)."""
    val_fraction: float = 0.2
    """Share of "auto"-split sessions that go to validation (whole sessions)."""
    split_seed: int = 0
    steps_per_epoch: int | None = None
    """Batches per epoch; None = one pass over the training windows."""
    grad_clip_norm: float | None = 10.0
    lr_decay_epochs: int = 0
    """The last this-many epochs anneal the learning rate from ``lr`` to ``lr_min`` (half cosine); 0: constant, as
    the paper. May be raised when resuming a constant-rate run (anneals its tail)."""
    lr_min: float = 1e-5
    select_by: str = "loss"
    """Best-checkpoint criterion on the validation set: "loss" (paper) or "grf_rmse"."""
    damping_fraction: float = 0.1
    """lambda = damping_fraction x median ||J_i|| on the training frames (when model.dls_damping is None)."""
    model: GRFModelConfig = field(default_factory=GRFModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)

    def __post_init__(self):
        if isinstance(self.model, dict):
            self.model = _from_dict(GRFModelConfig, self.model, "model")
        if isinstance(self.loss, dict):
            self.loss = _from_dict(LossConfig, self.loss, "loss")
        for name in ("epochs", "batch_size"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"GRFTrainConfig.{name}: must be an int >= 1, got {getattr(self, name)!r}")
        if not self.lr > 0:
            raise ValueError(f"GRFTrainConfig.lr: must be > 0, got {self.lr}")
        if self.label not in LABEL_FIELDS:
            raise ValueError(f"GRFTrainConfig.label: must be one of {LABEL_FIELDS}, got {self.label!r}")
        if not 0 <= self.val_fraction < 1:
            raise ValueError(f"GRFTrainConfig.val_fraction: must be in [0, 1), got {self.val_fraction}")
        if self.steps_per_epoch is not None and self.steps_per_epoch < 1:
            raise ValueError(f"GRFTrainConfig.steps_per_epoch: must be >= 1 or None, got {self.steps_per_epoch}")
        if self.grad_clip_norm is not None and not self.grad_clip_norm > 0:
            raise ValueError(f"GRFTrainConfig.grad_clip_norm: must be > 0 or None, got {self.grad_clip_norm}")
        if not (isinstance(self.lr_decay_epochs, int) and 0 <= self.lr_decay_epochs <= self.epochs):
            raise ValueError(
                f"GRFTrainConfig.lr_decay_epochs: must be an int in [0, epochs], got {self.lr_decay_epochs!r}"
            )
        if not 0 < self.lr_min <= self.lr:
            raise ValueError(f"GRFTrainConfig.lr_min: must be in (0, lr], got {self.lr_min}")
        if self.select_by not in SELECT_BY:
            raise ValueError(f"GRFTrainConfig.select_by: must be one of {SELECT_BY}, got {self.select_by!r}")
        if not self.damping_fraction > 0:
            raise ValueError(f"GRFTrainConfig.damping_fraction: must be > 0, got {self.damping_fraction}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> GRFTrainConfig:
        return _from_dict(cls, d, "config")


def _from_dict(cls, d: dict, where: str):
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {unknown} for {cls.__name__}")
    return cls(**d)


@dataclass
class TrainResult:
    out_dir: Path
    best_epoch: int
    best_val: float
    history: list[dict]

    @property
    def best_checkpoint(self) -> Path:
        return self.out_dir / "best.pt"


def build_model(
    config: GRFModelConfig, nominal_mass: np.ndarray | None = None, effort: np.ndarray | None = None
) -> GRFPINN:
    """A fresh GRFPINN with the G1's nominal mass matrix and effort limits (from the MJCF unless given)."""
    nominal_mass = nominal_mass_matrix() if nominal_mass is None else nominal_mass
    effort = effort_limits() if effort is None else effort
    return GRFPINN(config, nominal_mass, effort)


def load_checkpoint(path: str | Path, device: str = "cpu") -> tuple[GRFPINN, dict]:
    """Rebuild the model of a checkpoint on ``device`` (eval mode); returns (model, checkpoint dict)."""
    path = Path(path)
    if path.is_dir():
        path = path / "best.pt"
    if not path.is_file():
        raise FileNotFoundError(f"GRF checkpoint not found: {path}")
    ckpt = safe_torch_load(path, map_location="cpu")
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointLoadError(f"{path}: not a {CHECKPOINT_FORMAT} checkpoint")
    if ckpt.get("version") != CHECKPOINT_VERSION:
        raise CheckpointLoadError(f"{path}: checkpoint version {ckpt.get('version')}, this code reads "
                                  f"{CHECKPOINT_VERSION}")  # fmt: skip
    try:
        ckpt["config"] = upgrade_config_dict(ckpt["config"])
        config = GRFTrainConfig.from_dict(ckpt["config"])
        model = build_model(config.model, ckpt["nominal_mass"], ckpt["effort_limit"])
        model.load_state_dict(ckpt["model_state"])
        model.dls_damping = float(ckpt["dls_damping"])
    except (KeyError, TypeError, RuntimeError, ValueError) as e:
        first = (str(e).strip().splitlines() or [""])[0][:160]
        message = f"{path}: damaged {CHECKPOINT_FORMAT} checkpoint ({type(e).__name__}: {first})"
        raise CheckpointLoadError(message) from e
    return model.to(torch.device(resolve_device(device))).eval(), ckpt


@torch.no_grad()
def evaluate_loss(model: GRFPINN, windows: WindowSet, stats: dict, config: GRFTrainConfig) -> dict[str, float]:
    """Mean loss terms and GRF RMSE [N] (last frame, hard clamp) over all windows of a split."""
    was_training = model.training
    model.eval()
    sums: dict[str, float] = {}
    sq_err, peak_sq_err, count = 0.0, 0.0, 0
    for start in range(0, len(windows), config.batch_size):
        idx = torch.arange(start, min(start + config.batch_size, len(windows)), device=windows.device)
        batch = windows.gather(idx)
        out = model(batch["features"])
        total, terms = _loss(model, out, batch, stats, config)
        n = idx.shape[0]
        for key, value in {"loss": total, **terms}.items():
            sums[key] = sums.get(key, 0.0) + float(value) * n
        sq_err += float((out.force[:, -1] - batch["labels"][:, -1]).square().sum())
        if out.peak is not None:
            peak_sq_err += float((out.peak[:, -1] - batch[PEAK_FIELD][:, -1]).square().sum())
        count += n
    model.train(was_training)
    result = {k: v / max(count, 1) for k, v in sums.items()}
    result["grf_rmse"] = math.sqrt(sq_err / max(2 * count, 1))
    if model.config.peak_head:
        result["peak_rmse"] = math.sqrt(peak_sq_err / max(2 * count, 1))
    return result


def _loss(model, out, batch, stats, config):
    peak = {"peak_target": batch[PEAK_FIELD], "peak_std": stats["peak_std"]} if out.peak is not None else {}
    return grf_pinn_loss(
        out, batch["labels"], force_mean=stats["force_mean"], force_std=stats["force_std"],
        effort_limit=model.effort_limit, config=config.loss, **peak,
    )  # fmt: skip


def _checkpoint(model, config, stats, epoch, val, extra) -> dict:
    return {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "epoch": epoch,
        "config": config.to_dict(),
        "model_state": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "dls_damping": model.dls_damping,
        "nominal_mass": model.dynamics.nominal_mass.cpu().double().numpy(),
        "effort_limit": model.effort_limit.cpu().double().numpy(),
        "stats": {k: v.detach().cpu() for k, v in stats.items()},
        "val": val,
        "git": git_revision(),
        **extra,
    }


def _mass_prior(train_set: WindowSet, config: GRFTrainConfig, device, log) -> tuple[torch.Tensor, torch.Tensor]:
    """(q (P, 29), M_sim(q) (P, 29, 29)) on ``device`` for P poses drawn under the seed (the simulator's joint-space
    mass matrix of the MJCF the env uses, ``mass_check.simulator_mass_matrices``): the default pose, training poses,
    and a ``mass_prior_interpolate`` share of poses between the default pose and a training pose."""
    from quietwalk_warp.envs.g1_model import DEFAULT_POSE

    from .data import FEATURE_SLICES
    from .mass_check import simulator_mass_matrices

    t0 = time.perf_counter()
    rows = train_set.features.shape[0]
    generator = torch.Generator().manual_seed(config.seed + 7)
    pick = torch.randperm(rows, generator=generator)[: config.loss.mass_prior_poses]
    count = len(pick)
    q = train_set.features[pick.to(train_set.features.device)][:, FEATURE_SLICES["q"]].detach().float().cpu()
    q0 = torch.as_tensor(DEFAULT_POSE, dtype=torch.float32)
    between = torch.rand(count, generator=generator) < config.loss.mass_prior_interpolate
    alpha = torch.rand(count, 1, generator=generator)
    q = torch.where(between[:, None], q0 + alpha * (q - q0), q)
    q[0] = q0
    m_sim = simulator_mass_matrices(q.numpy(), device=str(device))  # "cpu" or "cuda:N" (from resolve_device)
    log(f"mass prior: simulator M(q) at {len(q)} poses, {int(between.sum())} between the default and a training "
        f"pose ({time.perf_counter() - t0:.1f} s)")  # fmt: skip
    return q.to(device), torch.as_tensor(m_sim, dtype=torch.float32, device=device)


def _comparable(d: dict) -> dict:
    """The config fields a resumed run must share with the run it continues (not its length, device or schedule).
    Read through ``GRFTrainConfig`` first, so a run saved before a field existed compares with that field's default."""
    d = GRFTrainConfig.from_dict(upgrade_config_dict(d)).to_dict()
    return {k: v for k, v in d.items() if k not in ("epochs", "device", "lr_decay_epochs", "lr_min")}


WIDENING_FIELDS = ("peak_head", "mass_anchor")
"""Model-config fields a warm start may turn on over its checkpoint: the landing-peak head (two more outputs of the
Sequence-Net's last layer, started fresh) and the mass anchor (a pose buffer; M(q) shifts by the KAN's constant value
at the default pose). Everything the trained model has is kept, so a shipped predictor can be refreshed into them."""


def _warm_start(model: GRFPINN, init: str | Path, config: GRFTrainConfig, log) -> None:
    """Load a trained checkpoint's weights, normalisation buffers and DLS damping into ``model`` (same model config,
    except the ``WIDENING_FIELDS`` it may turn on)."""
    trained, ckpt = load_checkpoint(init, "cpu")  # checks the format and version
    theirs, ours = asdict(trained.config), asdict(config.model)
    differ = sorted(k for k in ours if ours[k] != theirs.get(k))
    widened = [k for k in differ if k in WIDENING_FIELDS and ours[k] and not theirs.get(k)]
    if set(differ) - set(widened):
        raise ValueError(f"train_grf: init {init} has another model config (fields "
                         f"{', '.join(k for k in differ if k not in widened)}); warm start needs the same "
                         "architecture (it may only add: " + ", ".join(WIDENING_FIELDS) + ")")  # fmt: skip
    state = model.state_dict()
    for key, value in trained.state_dict().items():
        if key not in state:
            raise ValueError(f"train_grf: init {init}: parameter {key} has no place in this model")
        target = state[key]
        if target.shape == value.shape:
            target.copy_(value)
        elif key.startswith("sequence.head.") and target.shape[1:] == value.shape[1:] and \
                target.shape[0] > value.shape[0]:  # fmt: skip
            target[: value.shape[0]].copy_(value)  # the peak head's rows keep their initialisation
        else:
            raise ValueError(f"train_grf: init {init}: parameter {key} is {tuple(value.shape)}, this model's "
                             f"{tuple(target.shape)}")  # fmt: skip
    model.dls_damping = trained.dls_damping
    extra = f", adding {', '.join(widened)}" if widened else ""
    log(f"warm start from {init} (its epoch {ckpt.get('epoch', '?')}){extra}")


def learning_rate(config: GRFTrainConfig, epoch: int) -> float:
    """Adam's rate in ``epoch`` (0-based): ``lr``, then a half-cosine to ``lr_min`` over the last lr_decay_epochs."""
    start = config.epochs - config.lr_decay_epochs
    if config.lr_decay_epochs == 0 or epoch < start:
        return config.lr
    t = (epoch - start + 1) / config.lr_decay_epochs
    return config.lr_min + (config.lr - config.lr_min) * 0.5 * (1.0 + math.cos(math.pi * t))


def train_grf(
    data: str | Path | GRFDataset,
    out_dir: str | Path,
    config: GRFTrainConfig | None = None,
    *,
    resume: bool = True,
    init: str | Path | None = None,
    log: Callable[[str], None] | None = print,
    on_epoch: Callable[[dict], None] | None = None,
) -> TrainResult:
    """Train one PINN; returns the best epoch and its validation value. Resumes from ``out_dir/last.pt`` if there.

    ``init``: a trained checkpoint to start from (warm start: its weights, input normalisation and DLS damping; a
    fresh optimiser and schedule), e.g. to refresh a critic with a new policy's walking data in a few epochs. Its
    model config must equal ``config.model``. A resumable run in ``out_dir`` takes precedence over ``init``.
    ``on_epoch(record)`` after each epoch's history record (losses, val metrics, lr): progress bars, TensorBoard.

    Raises:
        ValueError: empty train or validation split, a resumable run in ``out_dir`` with a different config, or an
            ``init`` checkpoint of another model config.
    """
    config = config or GRFTrainConfig()
    log = log or (lambda _: None)
    device = torch.device(resolve_device(config.device))
    out_dir = Path(out_dir)
    dataset = data if isinstance(data, GRFDataset) else load_dataset(data, expected_rate_hz=RATE_HZ)
    splits = split_sessions(dataset, val_fraction=config.val_fraction, seed=config.split_seed)
    for name in ("train", "val"):
        if not splits[name]:
            raise ValueError(f"train_grf: the {name} split is empty (sessions: {len(dataset.sessions)}); "
                             "add sessions or set their 'split'")  # fmt: skip
    H = config.model.history
    fields = config.model.feature_fields
    peak = config.model.peak_head
    train_set = WindowSet(splits["train"], history=H, label=config.label, motion_modes=dataset.motion_modes,
                          device=device, fields=fields, peak=peak)  # fmt: skip
    val_set = WindowSet(splits["val"], history=H, label=config.label, motion_modes=dataset.motion_modes, device=device,
                        fields=fields, peak=peak)  # fmt: skip
    if len(train_set) == 0 or len(val_set) == 0:
        raise ValueError(f"train_grf: no {H}-frame windows in the train or val split (sessions shorter than H?)")
    stats = train_set.stats()
    torch.manual_seed(config.seed)
    model = build_model(config.model).to(device)
    if init is not None:  # the trained model's weights, normalisation and damping
        _warm_start(model, init, config, log)
    else:
        model.set_normalisation(stats["feature_mean"], stats["feature_std"])
        if config.model.dls_damping is None:
            model.calibrate_damping(train_set.features, config.damping_fraction)
        else:
            model.dls_damping = config.model.dls_damping
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
    generator = torch.Generator(device="cpu").manual_seed(config.seed)
    mass_prior = _mass_prior(train_set, config, device, log) if config.loss.weights.mass > 0 else None
    extra = {
        "dataset": {"meta": dataset.meta, **{f"{k}_sessions": [s.id for s in v] for k, v in splits.items()},
                    "train_pairings": sorted({session_pairing(s.meta) for s in splits["train"]})},
        "modes": train_set.mode_names,
        **({"init_from": str(init)} if init is not None else {}),
    }
    history: list[dict] = []
    best_val, best_epoch, start_epoch = math.inf, -1, 0
    last_path = out_dir / "last.pt"
    if resume and last_path.is_file():
        try:
            last = safe_torch_load(last_path, map_location="cpu")
            same = _comparable(last["config"]) == _comparable(config.to_dict())
            if same:
                model.load_state_dict(last["model_state"])
                model.dls_damping = float(last["dls_damping"])
                optimizer.load_state_dict(last["optimizer"])
                generator.set_state(last["generator"])
                history, best_val, best_epoch = last["history"], last["best_val"], last["best_epoch"]
                start_epoch = last["epoch"] + 1
        except (CheckpointLoadError, KeyError, TypeError, RuntimeError) as e:
            raise CheckpointLoadError(f"train_grf: cannot resume from {last_path} ({e}); use --no-resume or another "
                                      "--out") from e
        if not same:
            raise ValueError(
                f"train_grf: {last_path} was written with a different config; use another --out or no resume"
            )
        log(f"resuming from {last_path} at epoch {start_epoch}")
    atomic_write_json(out_dir / "config.json", config.to_dict())
    steps = config.steps_per_epoch or math.ceil(len(train_set) / config.batch_size)
    for epoch in range(start_epoch, config.epochs):
        t0 = time.perf_counter()
        lr = learning_rate(config, epoch)
        for group in optimizer.param_groups:
            group["lr"] = lr
        model.train()
        order = torch.randperm(len(train_set), generator=generator)
        sums: dict[str, float] = {}
        for step in range(steps):
            lo = (step * config.batch_size) % len(train_set)
            idx = order[lo : lo + config.batch_size].to(device)
            batch = train_set.gather(idx)
            out = model(batch["features"])
            total, terms = _loss(model, out, batch, stats, config)
            if mass_prior is not None:
                q_m, m_ref = mass_prior
                pick = torch.randint(len(q_m), (config.loss.mass_prior_batch,), generator=generator).to(device)
                terms["mass"] = mass_prior_loss(model.dynamics.mass_matrix, q_m[pick], m_ref[pick])
                total = total + config.loss.weights.mass * terms["mass"]
            optimizer.zero_grad(set_to_none=True)
            total.backward()
            if config.grad_clip_norm is not None:
                torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip_norm)
            optimizer.step()
            for key, value in {"loss": total, **terms}.items():
                sums[key] = sums.get(key, 0.0) + float(value.detach())
        train_terms = {k: v / steps for k, v in sums.items()}
        val = evaluate_loss(model, val_set, stats, config)
        record = {"epoch": epoch, "lr": lr, "train": train_terms, "val": val, "seconds": time.perf_counter() - t0}
        history.append(record)
        if on_epoch is not None:
            on_epoch(record)
        criterion = val[config.select_by]
        if criterion < best_val:
            best_val, best_epoch = criterion, epoch
            atomic_torch_save(out_dir / "best.pt", _checkpoint(model, config, stats, epoch, val, extra))
        state = _checkpoint(model, config, stats, epoch, val, extra)
        state.update(optimizer=optimizer.state_dict(), generator=generator.get_state(), history=history,
                     best_val=best_val, best_epoch=best_epoch)  # fmt: skip
        atomic_torch_save(last_path, state)
        atomic_write_json(out_dir / "history.json", history)
        log(
            f"epoch {epoch + 1}/{config.epochs}  train {train_terms['loss']:.4f} (grf {train_terms['grf']:.4f} "
            f"dyn {train_terms['dyn']:.4f} swing {train_terms['swing']:.4f} smooth {train_terms['smooth']:.4f}"
            + (f" mass {train_terms['mass']:.4f}" if "mass" in train_terms else "")
            + (f" peak {train_terms['peak']:.4f}" if "peak" in train_terms else "") + ")  "
            f"val {val['loss']:.4f} rmse {val['grf_rmse']:.2f} N"
            + (f" peak rmse {val['peak_rmse']:.2f} N" if "peak_rmse" in val else "") + f"  {record['seconds']:.1f} s"
            + ("  *" if best_epoch == epoch else "")
        )
    return TrainResult(out_dir, best_epoch, best_val, history)


def train_ablation(
    data: str | Path | GRFDataset,
    out_dir: str | Path,
    config: GRFTrainConfig | None = None,
    *,
    names: tuple[str, ...] = ABLATIONS,
    resume: bool = True,
    log: Callable[[str], None] | None = print,
    on_epoch: Callable[[str, dict], None] | None = None,
) -> dict[str, TrainResult]:
    """Train the ablation configs (C1-C5) with the same seed, data and split into ``out_dir/<name>``."""
    config = config or GRFTrainConfig()
    dataset = data if isinstance(data, GRFDataset) else load_dataset(data, expected_rate_hz=RATE_HZ)
    results = {}
    for name in names:
        weights: LossWeights = ablation_weights(name, config.loss.weights)
        cfg = replace(copy.deepcopy(config), loss=replace(config.loss, weights=weights))
        (log or (lambda _: None))(f"== {name}: weights {json.dumps(asdict(weights))}")
        hook = (lambda record, name=name: on_epoch(name, record)) if on_epoch is not None else None
        results[name] = train_grf(dataset, Path(out_dir) / name, cfg, resume=resume, log=log, on_epoch=hook)
    return results
