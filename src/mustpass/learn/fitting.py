"""Fitting a probe network: the optimisation, and the choice of the weights on validation only.

:func:`fit` optimises a network on the training samples of one graph,
:func:`fit_general` on the samples of many graphs (a step averages the loss over
chunks of several graphs); both score the validation side as they go and keep the
weights of the best validation score, the untrained network included, so the result
is never worse on validation than the network it started from. :class:`TrainConfig`
holds the hyper-parameters, :class:`FitResult` what came out.

Notes
-----
*Batches of the general model.* The network runs on copies of one graph at a time
(:class:`~mustpass.learn.inputs.GraphInputs`). An optimiser step takes
``graphs_per_step`` chunks of up to ``batch_size / graphs_per_step`` samples, each
chunk from one graph, and averages the tie-aware loss
(:func:`~mustpass.learn.metrics.set_loss`) over all their samples: every step sees
several graphs, so no step fits one graph alone.
"""

from __future__ import annotations

import copy
import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import torch

from mustpass.errors import ModelError
from mustpass.learn.inputs import GraphInputs, batch_logits
from mustpass.learn.metrics import LOSSES, batch_loss, batch_slices, evaluate_general_sides, evaluate_samples
from mustpass.learn.samples import GraphSamples, Samples

__all__ = ["TrainConfig", "FitResult", "CURVE_ROWS_PER_EPOCH", "fit", "fit_general"]

#: Curve rows per epoch, at most (train loss/accuracy averaged over the steps between rows).
CURVE_ROWS_PER_EPOCH = 50


@dataclass
class TrainConfig:
    """Training hyper-parameters (paper §5.5: Adam, lr 1e-4, batches of 32, early stopping).

    ``patience`` counts epochs without a better validation top-1 (ties: lower
    validation loss); ``eval_every`` is the number of steps between two evaluations
    of the validation side logged in the curves (``None``: at the end of each epoch
    only, which is always evaluated); ``max_steps`` caps the optimiser steps
    (``None``: no cap); ``loss`` is ``"set"`` or ``"label"`` (module Notes);
    ``lr_decay`` multiplies the learning rate after every epoch; ``val_share`` is
    the share of training roots moved to validation when the dataset has no
    ``val`` side; ``time_limit`` (seconds of fitting, ``None``: none) stops training
    after the step that passes it, as ``max_steps`` does (validation is scored there,
    and the best validated weights are kept).
    """

    epochs: int = 200
    lr: float = 1e-4
    batch_size: int = 32
    patience: int = 10
    seed: int = 0
    eval_every: int | None = None
    max_steps: int | None = None
    loss: str = "set"
    lr_decay: float = 1.0
    val_share: float = 0.15
    time_limit: float | None = None

    def check(self) -> None:
        """Raise :class:`ModelError` for values out of range."""
        if self.epochs < 1 or self.batch_size < 1 or self.patience < 1 or not self.lr > 0:
            raise ModelError(f"epochs, batch_size, patience must be >= 1 and lr > 0: {self}")
        if self.eval_every is not None and self.eval_every < 1:
            raise ModelError(f"eval_every must be >= 1 or None, got {self.eval_every}")
        if self.max_steps is not None and self.max_steps < 1:
            raise ModelError(f"max_steps must be >= 1 or None, got {self.max_steps}")
        if self.loss not in LOSSES:
            raise ModelError(f"loss must be one of {', '.join(LOSSES)}, got {self.loss!r}")
        if not 0 < self.lr_decay <= 1:
            raise ModelError(f"lr_decay must be in (0, 1], got {self.lr_decay}")
        if not 0 < self.val_share < 1:
            raise ModelError(f"val_share must be in (0, 1), got {self.val_share}")
        if self.time_limit is not None and not self.time_limit > 0:
            raise ModelError(f"time_limit must be > 0 seconds or None, got {self.time_limit}")


@dataclass
class FitResult:
    """What :func:`fit` returns: the chosen weights and how they were chosen."""

    state: dict[str, torch.Tensor]
    best_epoch: int
    best_val: dict[str, float]
    epochs_run: int
    steps: int
    stopped_early: bool
    seconds: float
    curves: list[dict[str, Any]] = field(default_factory=list)


def fit(net: torch.nn.Module, inputs: GraphInputs, train: Samples, val: Samples, tc: TrainConfig, *,
        log_dir: str | os.PathLike[str] | None = None, progress: bool = True) -> FitResult:
    """Optimise ``net`` on ``train``; choose the epoch on ``val`` only.

    The validation side is scored before the first step and after each epoch; the
    weights with the best validation top-1 (ties: lower validation loss) are kept,
    the untrained network included (epoch 0: an untrained ``mpnn`` is the
    local-search rule, so training never ships a network below it), and training
    stops after ``tc.patience`` epochs without a better one. No other side is read.
    ``log_dir``: TensorBoard events. ``net`` ends with the chosen weights loaded.
    """
    from tqdm.auto import tqdm

    tc.check()
    if len(train) == 0 or len(val) == 0:
        raise ModelError(f"needs train and validation samples (has {len(train)} and {len(val)})")
    dev = inputs.device
    torch.manual_seed(tc.seed)
    gen = torch.Generator().manual_seed(tc.seed)
    opt = torch.optim.Adam(net.parameters(), lr=tc.lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=tc.lr_decay)
    tr = train.tensors(dev)
    batch_norm = any(isinstance(m, torch.nn.modules.batchnorm._BatchNorm) for m in net.modules())

    def score(start: torch.Tensor, end: torch.Tensor, mand: torch.Tensor) -> torch.Tensor:
        return batch_logits(net, inputs, start, end, mand)

    def validate() -> dict[str, Any]:
        was = net.training
        net.eval()
        m = evaluate_samples(score, val, inputs, tc.loss)
        net.train(was)
        return m

    writer = None
    if log_dir is not None:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(log_dir=str(log_dir))
    rows: list[dict[str, Any]] = []
    best_key: tuple[float, float] = (-math.inf, -math.inf)
    best = FitResult(copy.deepcopy(net.state_dict()), 0, {}, 0, 0, False, 0.0, rows)
    bad = step = epoch = 0
    # a curve row per log_every steps (means over them): about CURVE_ROWS_PER_EPOCH rows an epoch
    log_every = max(1, math.ceil(math.ceil(len(train) / tc.batch_size) / CURVE_ROWS_PER_EPOCH))
    pending: list[tuple[float, float]] = []
    t0 = time.perf_counter()
    m = validate()  # epoch 0: the untrained network
    rows.append({"step": 0, "epoch": 0, "val_loss": m["loss"], "val_accuracy": m["top1"], "val_top3": m["top3"]})
    best_key = (m["top1"], -m["loss"])
    best.best_val = {"top1": m["top1"], "loss": m["loss"], "top3": m["top3"]}
    bar = tqdm(range(1, tc.epochs + 1), desc="train", unit="epoch", disable=not progress, leave=False)
    try:
        for epoch in bar:
            net.train()
            perm = torch.randperm(len(train), generator=gen).to(dev)
            batches = batch_slices(len(train), tc.batch_size)
            capped = False
            for b, sl in enumerate(batches):
                idx = perm[sl]
                if batch_norm and len(idx) < 2:  # batch norm needs two samples to train
                    continue
                logits = batch_logits(net, inputs, tr["start"][idx], tr["end"][idx], tr["mandatory"][idx])
                loss = batch_loss(tc.loss, logits, tr["optimal"][idx], tr["target"][idx])
                opt.zero_grad()
                loss.backward()
                opt.step()
                step += 1
                with torch.no_grad():
                    pick = logits.argmax(1, keepdim=True)
                    acc = float(torch.gather(tr["optimal"][idx], 1, pick).float().mean())
                pending.append((loss.item(), acc))
                capped = ((tc.max_steps is not None and step >= tc.max_steps)
                          or (tc.time_limit is not None and time.perf_counter() - t0 >= tc.time_limit))
                evaluate = b == len(batches) - 1 or capped or (tc.eval_every is not None and step % tc.eval_every == 0)
                if not evaluate and step % log_every:
                    continue
                row: dict[str, Any] = {"step": step, "epoch": epoch, "train_loss": float(np.mean([x[0] for x in pending])),
                                       "train_accuracy": float(np.mean([x[1] for x in pending]))}
                pending.clear()
                if evaluate:
                    m = validate()
                    row.update(val_loss=m["loss"], val_accuracy=m["top1"], val_top3=m["top3"])
                rows.append(row)
                if writer is not None:
                    for key, v in row.items():
                        if key not in ("step", "epoch"):
                            writer.add_scalar(key.replace("_", "/", 1), v, step)
                if capped:
                    break
            sched.step()
            last = next((r for r in reversed(rows) if "val_loss" in r and r["epoch"] == epoch), None)
            if last is None:  # an epoch with no step (a batch of one under batch norm)
                m = validate()
                last = {"val_loss": m["loss"], "val_accuracy": m["top1"], "val_top3": m["top3"]}
            bar.set_postfix(loss=f"{rows[-1]['train_loss']:.3f}" if rows else "-",
                            val_loss=f"{last['val_loss']:.3f}", val_acc=f"{last['val_accuracy']:.4f}")
            key = (last["val_accuracy"], -last["val_loss"])
            if key > best_key:
                best_key, bad = key, 0
                best.state, best.best_epoch = copy.deepcopy(net.state_dict()), epoch
                best.best_val = {"top1": last["val_accuracy"], "loss": last["val_loss"], "top3": last["val_top3"]}
            else:
                bad += 1
                if bad >= tc.patience:
                    best.stopped_early = True
                    break
            if capped:
                break
    finally:
        bar.close()
        if writer is not None:
            writer.flush()
            writer.close()
    net.load_state_dict(best.state)
    best.epochs_run, best.steps, best.seconds = epoch, step, time.perf_counter() - t0
    return best


def _chunks(sets: Sequence[GraphSamples], size: int, gen: torch.Generator) -> list[tuple[int, torch.Tensor]]:
    """Every training sample once, as ``(graph, indices)`` chunks of at most ``size``, shuffled."""
    out = []
    for g, gs in enumerate(sets):
        perm = torch.randperm(len(gs), generator=gen)
        out += [(g, perm[i:i + size]) for i in range(0, len(gs), size)]
    order = torch.randperm(len(out), generator=gen).tolist()
    return [out[i] for i in order]


def fit_general(net: torch.nn.Module, train: Sequence[GraphSamples], val: Sequence[GraphSamples], tc: TrainConfig,
                *, graphs_per_step: int = 4, eval_every: int | None = None, progress: bool = True) -> FitResult:
    """Optimise ``net`` on the samples of many graphs; choose the weights on ``val`` graphs only.

    Each step averages the loss over ``graphs_per_step`` one-graph chunks (module
    Notes). Validation (before the first step, every ``eval_every`` steps, and at the
    end of each epoch) scores the validation graphs; the weights with the best
    validation top-1 on the *roots* (the instances as drawn, which is what a probe is
    asked; ties: top-1 on all samples, then lower loss) are kept, so the fit is never
    worse on validation than the untrained network, which is the local-search rule
    (:class:`~mustpass.learn.nets.ProbeMPNN`). Training stops after ``tc.patience``
    validations without a better one, at ``tc.max_steps`` or after ``tc.time_limit``
    seconds.
    """
    from tqdm.auto import tqdm

    tc.check()
    if not train or not val:
        raise ModelError(f"needs training and validation graphs (has {len(train)} and {len(val)})")
    if graphs_per_step < 1:
        raise ModelError(f"graphs_per_step must be >= 1, got {graphs_per_step}")
    torch.manual_seed(tc.seed)
    gen = torch.Generator().manual_seed(tc.seed)
    opt = torch.optim.Adam(net.parameters(), lr=tc.lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=tc.lr_decay)
    tensors = [gs.samples.tensors(gs.inputs.device) for gs in train]
    chunk = max(1, tc.batch_size // graphs_per_step)
    rows: list[dict[str, Any]] = []
    best = FitResult(copy.deepcopy(net.state_dict()), 0, {}, 0, 0, False, 0.0, rows)
    best_key = (-math.inf, -math.inf, -math.inf)
    bad = step = epoch = 0
    pending: list[tuple[float, float]] = []
    t0 = time.perf_counter()
    stop = False

    def validate() -> bool:
        """Score ``val``, keep the weights when they are the best so far; True when they are."""
        nonlocal best_key
        m, r = evaluate_general_sides(net, val)
        row: dict[str, Any] = {"step": step, "epoch": epoch}
        if pending:  # none before the first step
            row.update(train_loss=float(np.mean([x[0] for x in pending])),
                       train_accuracy=float(np.mean([x[1] for x in pending])))
        row.update(val_loss=m["loss"], val_accuracy=m["top1"], val_top3=m["top3"], val_roots_accuracy=r["top1"])
        pending.clear()
        rows.append(row)
        bar.set_postfix(loss=f"{row.get('train_loss', math.nan):.3f}", val_roots=f"{r['top1']:.4f}", epoch=epoch)
        key = (r["top1"], m["top1"], -m["loss"])
        if key <= best_key:
            return False
        best_key = key
        best.state, best.best_epoch = copy.deepcopy(net.state_dict()), epoch
        best.best_val = {"top1": m["top1"], "roots_top1": r["top1"], "loss": m["loss"], "top3": m["top3"], "step": step}
        return True

    bar = tqdm(total=None, desc="train", unit="step", disable=not progress, leave=False)
    try:
        validate()  # step 0: the untrained network
        for epoch in range(1, tc.epochs + 1):
            net.train()
            chunks = _chunks(train, chunk, gen)
            for b in range(0, len(chunks), graphs_per_step):
                group = chunks[b:b + graphs_per_step]
                total = sum(len(ix) for _, ix in group)
                opt.zero_grad()
                loss_sum = hit_sum = 0.0
                for g, ix in group:
                    gs, t = train[g], tensors[g]
                    logits = batch_logits(net, gs.inputs, t["start"][ix], t["end"][ix], t["mandatory"][ix])
                    loss = batch_loss(tc.loss, logits, t["optimal"][ix], t["target"][ix])
                    (loss * (len(ix) / total)).backward()
                    loss_sum += float(loss.detach()) * len(ix)
                    with torch.no_grad():
                        hit_sum += float(torch.gather(t["optimal"][ix], 1, logits.argmax(1, keepdim=True)).sum())
                opt.step()
                step += 1
                bar.update(1)
                pending.append((loss_sum / total, hit_sum / total))
                stop = ((tc.max_steps is not None and step >= tc.max_steps)
                        or (tc.time_limit is not None and time.perf_counter() - t0 >= tc.time_limit))
                last_of_epoch = b + graphs_per_step >= len(chunks)
                if not (stop or last_of_epoch or (eval_every is not None and step % eval_every == 0)):
                    continue
                if validate():
                    bad = 0
                else:
                    bad += 1
                    if bad >= tc.patience:
                        best.stopped_early = stop = True
                if stop:
                    break
            sched.step()
            if stop:
                break
    finally:
        bar.close()
    net.load_state_dict(best.state)
    best.epochs_run, best.steps, best.seconds = epoch, step, time.perf_counter() - t0
    return best
