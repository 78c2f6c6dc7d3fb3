"""``tweenkit train``: TWTR on any dataset retargeted to LaFAN1 (section 3.3 by default).

Adam, lr 1e-4, dropout 0.2, batch 64 unless a config file says otherwise (TOML with
``[train]``, ``[model]`` and ``[mix]`` tables). Every ``eval_every`` steps (an "epoch"
here) it measures the validation L2P (LaFAN1 protocol, transitions of 15 and 30 frames)
next to SLERP's and writes a resumable checkpoint (weights, optimizer state, config,
history). Runs on CUDA when present, else CPU; under ``torchrun`` it trains with DDP
(gloo on CPU, nccl on GPU), each process sampling its own windows. With ``samplers = N`` the
batches are drawn in N worker processes while the network trains (:func:`batches`).
"""

from __future__ import annotations

import functools
import json
import math
import os
import time
import tomllib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from tweenkit.errors import UsageError
from tweenkit.model import checkpoint
from tweenkit.model.augment import Augment
from tweenkit.model.config import TwtrConfig
from tweenkit.model.data import LafanSet, LayoutMix, check_shares, layout_shares
from tweenkit.retarget import skeleton_retargeter
from tweenkit.tasks.benchmark import evaluate
from tweenkit.tasks.datasets import open_dataset
from tweenkit.tasks.lafan1_cache import load_split
from tweenkit.tasks.protocol import VALIDATION_LENGTHS, evaluation_windows, training_stats


@dataclass
class TrainConfig:
    steps: int = 20000
    batch: int = 64
    lr: float = 1e-4
    lr_final: float | None = None  # cosine decay to this after warm-up; None keeps lr constant
    warmup: int = 0
    seed: int = 0
    eval_every: int = 500
    val_windows: int = 256
    threads: int = 0
    samplers: int = 0  # worker processes drawing the batches; 0: drawn between steps, in this process
    relative_loss: bool = False  # each window's loss over its input filling's (tweenkit.model.losses)
    onnx: bool = True  # export model.onnx at the end (what completing runs; tweenkit.model.export)
    model: TwtrConfig = field(default_factory=TwtrConfig)
    mix: LayoutMix = field(default_factory=LayoutMix)
    augment: Augment | None = None  # None: no augmentation (the first packaged model's setting)
    varied: str | None = None  # the varied-motion pack, mixed into the training clips (tweenkit.tasks.varied)
    studios: str | None = None  # the studios-dev pack: its training sources mixed in (tweenkit.tasks.studios)
    sources: dict | None = None  # [sources]: share of the windows per group ("main", the packs' groups), or per layout

    def __post_init__(self) -> None:
        if self.samplers < 0:  # refused with the config, not when the first batch is asked for
            raise ValueError(f"samplers = {self.samplers}: worker processes, 0 or more")

    @classmethod
    def from_file(cls, path: str | Path | None) -> TrainConfig:
        if not path:
            return cls()
        try:
            data = tomllib.loads(Path(path).read_text())
        except FileNotFoundError:
            raise UsageError("no such config file", path) from None
        except tomllib.TOMLDecodeError as e:
            raise UsageError(f"not valid TOML ({e})", path) from None
        try:
            aug = Augment(**data["augment"]) if "augment" in data else None
            cfg = cls(
                **data.get("train", {}),
                model=TwtrConfig.from_dict(data.get("model", {})),
                mix=LayoutMix(**data.get("mix", {})),
                augment=aug,
                sources=data.get("sources"),
            )
            cfg.check_sources()
            return cfg
        except (TypeError, ValueError) as e:
            raise UsageError(f"bad setting ({e})", path) from None

    def check_sources(self) -> None:
        """Raise ValueError unless every ``[sources]`` table names exactly the groups training will
        have ("main", the varied pack's categories when ``varied`` is set, "studios" when ``studios``
        is), before any data is read."""
        from tweenkit.tasks import studios
        from tweenkit.tasks.varied import CATEGORIES

        groups = {"main"} | (set(CATEGORIES) if self.varied else set()) | ({studios.GROUP} if self.studios else set())
        for table in layout_shares(self.sources).values():
            if table:
                check_shares(table, groups)

    def to_dict(self) -> dict:
        out = {
            "train": {k: v for k, v in asdict(self).items() if k not in ("model", "mix", "augment", "sources")},
            "model": self.model.to_dict(),
            "mix": asdict(self.mix),
        }
        if self.augment:
            out["augment"] = asdict(self.augment)
        if self.sources:
            out["sources"] = dict(self.sources)
        return out


def learning_rate(cfg: TrainConfig, step: int) -> float:
    if cfg.warmup and step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    if cfg.lr_final is None:
        return cfg.lr
    t = min(1.0, (step - cfg.warmup) / max(1, cfg.steps - cfg.warmup))
    return cfg.lr_final + 0.5 * (cfg.lr - cfg.lr_final) * (1 + math.cos(math.pi * t))


def _distributed():
    import torch
    import torch.distributed as dist

    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    rank = dist.get_rank() if world > 1 else 0
    return world, rank


def _optimizer_tensors(opt) -> tuple[dict, dict]:
    import torch

    tensors, meta = {}, {"param_groups": [{k: v for k, v in g.items() if k != "params"} for g in opt.param_groups]}
    for i, st in opt.state_dict()["state"].items():
        for k, v in st.items():
            tensors[f"{i}.{k}"] = v if torch.is_tensor(v) else torch.tensor(v)
    return tensors, meta


def _load_optimizer(opt, folder: Path) -> None:
    from safetensors.torch import load_file

    path = folder / checkpoint.OPTIMIZER
    if not path.exists():
        return
    flat = load_file(str(path))
    state: dict[int, dict] = {}
    for key, v in flat.items():
        i, name = key.split(".", 1)
        state.setdefault(int(i), {})[name] = v
    sd = opt.state_dict()
    sd["state"] = state
    opt.load_state_dict(sd)


def _weights_of(init: str | Path, model_config: TwtrConfig) -> dict:
    """The weights of checkpoint ``init``, checked against the new run's model shapes."""
    from tweenkit.model.network import Twtr

    source, _ = checkpoint.load(init)
    want = Twtr(model_config).state_dict()
    state = source.state_dict()
    if state.keys() != want.keys() or any(state[k].shape != want[k].shape for k in want):
        raise UsageError("its weights do not fit the new run's [model] shapes", init)
    return state


def validation_set(val: LafanSet, n_windows: int, seed: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Benchmark-protocol validation windows, a fixed subset."""
    rot, pos = evaluation_windows(val)
    if len(rot) == 0:
        return None
    pick = np.random.default_rng(seed).permutation(len(rot))[:n_windows]
    return rot[pick], pos[pick]


def _model_and_optimizer(cfg: TrainConfig, out: Path, init: str | Path | None, device) -> tuple:
    """The network and its optimizer: resumed from ``out`` (through :func:`checkpoint.load`, whose
    checks every load makes), or new, from ``init``'s weights when given. Also the step and history."""
    import torch

    from tweenkit.model.network import Twtr

    torch.manual_seed(cfg.seed)
    model = Twtr(cfg.model).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    if (out / checkpoint.CONFIG).exists() and (out / checkpoint.WEIGHTS).exists():
        saved, info = checkpoint.load(out)
        model.load_state_dict(saved.state_dict())
        _load_optimizer(opt, out)
        return model, opt, int(info.get("step", 0)), info.get("history", [])
    if init:
        model.load_state_dict(_weights_of(init, cfg.model))
    return model, opt, 0, []


def _sampler(train_set, cfg: TrainConfig, seed: int):
    """The training windows, with the config's mix and augmentations (mirroring needs the T-pose)."""
    from tweenkit.model.data import WindowSampler

    tpose = skeleton_retargeter(train_set.skeleton, "lafan1").t_rot
    return WindowSampler(
        train_set, seed=seed, mix=cfg.mix, interpolation=cfg.model.interpolation, aug=cfg.augment, tpose=tpose, shares=cfg.sources
    )


def batches(train_set, cfg: TrainConfig, seed: int):
    """The training batches: drawn here between steps, or ahead of the network in ``cfg.samplers``
    worker processes (:mod:`tweenkit.model.prefetch`)."""
    if cfg.samplers:
        from tweenkit.model.prefetch import prefetched

        yield from prefetched(functools.partial(_sampler, train_set, cfg), cfg.batch, seed, cfg.samplers)
    else:
        sampler = _sampler(train_set, cfg, seed)
        while True:
            yield sampler.sample(cfg.batch)


def _validation(method_class, model, val, slerp_val: dict, mean, std, parents) -> dict:
    """The validation L2P of the model (and SLERP's, measured once) at each validation length."""
    model.eval()
    method, record = method_class(model), {}
    for n in VALIDATION_LENGTHS:
        record[f"val_l2p_{n}"] = evaluate(method, *val, n, mean, std, parents)["l2p"]
        record[f"val_l2p_{n}_slerp"] = slerp_val[n]
    return record


def _info(cfg: TrainConfig, step: int, data, split, history: list, mean, std) -> dict:
    """The checkpoint's config.json (the optimizer's state is added beside it)."""
    return {
        "format": "tweenkit-twtr",
        "model": cfg.model.to_dict(),
        "config": cfg.to_dict(),
        "step": step,
        "data": str(data),
        "split": str(split) if split else None,
        "history": history,
        "position_stats": {"mean": mean.tolist(), "std": std.tolist()},
    }


def _finish(out: Path, cfg: TrainConfig, rank: int, world: int) -> None:
    """The end of a run: model.onnx exported (unless ``onnx = false``), the process group closed."""
    if rank == 0 and cfg.onnx and (out / checkpoint.WEIGHTS).exists():
        from tweenkit.model.export import export_checkpoint

        export_checkpoint(out)
    if world > 1:
        import torch.distributed as dist

        dist.barrier()
        dist.destroy_process_group()


def _log(out: Path, record: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "log.jsonl", "a") as f:
        f.write(json.dumps(record) + "\n")


def train_step(net, model, opt, b, offsets, parents, relative_loss: bool = False) -> tuple[float, dict]:
    """One optimiser step of ``net`` (``model``, or its DDP wrapper) on the batch ``b`` (a
    :class:`tweenkit.model.data.Batch`): the loss (:func:`tweenkit.model.losses.twtr_loss`) and its terms."""
    import torch

    from tweenkit.model.losses import twtr_loss

    def t(x, dtype=torch.float32):
        return torch.as_tensor(x, dtype=dtype, device=offsets.device)

    model.train()
    w = b.window
    q, p, v = net(t(w.rot), t(w.root), t(w.vel), t(w.tta), t(w.kind, torch.long))
    unknown = t(~b.known, torch.bool)
    baseline = (t(w.rot), t(w.root), t(w.vel)) if relative_loss else None
    joints = t(b.joints, torch.bool) if b.joints is not None else None
    loss, parts = twtr_loss(q, p, v, t(b.gt_rot), t(b.gt_root), t(b.gt_vel), unknown, offsets, parents, baseline, joints)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
    opt.step()
    return loss.item(), parts


def train(
    data: str | Path,
    split: str | Path | None,
    out: str | Path,
    config: TrainConfig | None = None,
    progress: Callable[[int, int, dict], None] | None = None,
    workers: int = 2,
    init: str | Path | None = None,
) -> dict:
    """Train (or resume) into ``out``; returns the last validation record. ``init``: a checkpoint whose
    weights a new run starts from (fine-tuning; its model settings must have the same shapes)."""
    import torch

    from tweenkit.methods.baselines import Slerp
    from tweenkit.methods.twtr import TwtrMethod

    cfg = config or TrainConfig()
    world, rank = _distributed()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    device = torch.device("cuda", rank % max(torch.cuda.device_count(), 1)) if torch.cuda.is_available() else torch.device("cpu")
    out = Path(out)
    ds = open_dataset(data, split)
    train_set = load_split(ds, "train", workers)
    val_set = load_split(ds, "val", workers) if "val" in ds.splits else None
    parents = train_set.skeleton.parents
    offsets = torch.as_tensor(train_set.skeleton.offsets, dtype=torch.float32, device=device)
    mean, std, _ = training_stats(train_set)  # L2P's statistics stay the main dataset's
    if cfg.varied:
        from tweenkit.tasks import varied

        train_set = train_set + varied.load(cfg.varied, "train")
    if cfg.studios:
        from tweenkit.tasks import studios

        train_set = train_set + studios.load(cfg.studios)
    val = validation_set(val_set, cfg.val_windows, cfg.seed) if val_set else None
    model, opt, step, history = _model_and_optimizer(cfg, out, init, device)
    net = model
    if world > 1:
        net = torch.nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)
    stream = batches(train_set, cfg, cfg.seed * 1000 + rank + step)
    slerp_val = {n: evaluate(Slerp(), *val, n, mean, std, parents)["l2p"] for n in VALIDATION_LENGTHS} if val else {}
    started = time.time()
    last: dict = {}

    while step < cfg.steps:
        for g in opt.param_groups:
            g["lr"] = learning_rate(cfg, step)
        loss, parts = train_step(net, model, opt, next(stream), offsets, parents, cfg.relative_loss)
        step += 1
        last = {"step": step, "loss": loss, **parts, "lr": opt.param_groups[0]["lr"]}
        if progress and rank == 0:
            progress(step, cfg.steps, last)
        if rank == 0 and step % 100 == 0:
            _log(out, {**last, "seconds": round(time.time() - started, 1)})
        if rank == 0 and (step % cfg.eval_every == 0 or step == cfg.steps):
            record = {**last, "seconds": round(time.time() - started, 1)}
            if val:
                record |= _validation(TwtrMethod, model, val, slerp_val, mean, std, parents)
            history.append(record)
            info = _info(cfg, step, data, split, history, mean, std)
            tensors, info["optimizer"] = _optimizer_tensors(opt)
            checkpoint.save(model, info, out, tensors)
            _log(out, record)
            last = record
    _finish(out, cfg, rank, world)
    return last
