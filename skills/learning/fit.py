"""One model's optimisation, the same for every trainer: SLAP's pi_I and pi_R, the monolithic
ablation and the PerAct baseline.

`fit` owns everything that does not depend on the model:

* epochs over the training demos in a fresh seeded order, each demo ``samples_per_demo`` times;
* one example per forward pass, built fresh (augmented) from its demo with the epoch's
  generator, gradients accumulated over ``batch_size`` examples per AdamW step, clipped to
  ``grad_clip``;
* validation after every epoch on un-augmented examples built once (each from its own seeded
  generator, so they do not depend on the training draws);
* which checkpoint is kept: the best by validation loss (the training loss where there are no
  validation demos, so then the last), or always the last; a checkpoint is written as soon as it
  is kept, so an interrupted run keeps it; optionally the best weights are reloaded after an
  epoch that did not improve (``reset_to_best``);
* a progress bar and the training record (`FitResult`: the per-epoch means of the loss and of
  every logged figure, the kept epoch, timings).

A trainer supplies a `FitTask`: the model, how one example is built from a demo, the loss with
the figures it logs, and how a checkpoint is written.

The random draws happen in a fixed order (the epoch's permutation, then each example's draws
in turn, then the model's own), and the optimiser, clipping and validation calls in a fixed
order too: a trainer that seeds torch before building its model gets the same weights and the
same losses from the same demos, seed and thread count, run after run.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Generic, TypeVar

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

Demo = TypeVar("Demo")
Example = TypeVar("Example")
Model = TypeVar("Model", bound=nn.Module)
Figures = dict[str, float]
KEEP_RULES = ("best", "last")


@dataclass(frozen=True)
class FitConfig:
    """One model's optimization.

    Fields:
        epochs: passes over the training demos.
        samples_per_demo: augmented samples drawn per demo per epoch (the data volume per epoch).
        batch_size: scenes whose gradients are accumulated per optimizer step.
        lr, weight_decay: AdamW.
        grad_clip: max gradient norm per step (0 = off).
        reset_to_best: after an epoch that did not improve validation, reload the best weights.
    """

    epochs: int = 40
    samples_per_demo: int = 1
    batch_size: int = 8
    lr: float = 5e-4
    weight_decay: float = 1e-4
    grad_clip: float = 1.0
    reset_to_best: bool = False

    def __post_init__(self) -> None:
        for name in ("epochs", "samples_per_demo", "batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.lr > 0 or self.weight_decay < 0 or self.grad_clip < 0:
            raise ValueError("need lr > 0, weight_decay >= 0 and grad_clip >= 0")


@dataclass(frozen=True)
class FitTask(Generic[Demo, Example]):
    """What one model's training supplies to `fit`.

    Fields:
        name: the model's name (progress bar, record).
        model: the module to train, its weights already initialised (seeded by the trainer).
        example: ``(demo, rng, train) -> example``; augmented, drawing from ``rng``, when ``train``.
        loss: ``(model, example) -> (loss tensor, logged figures)``; the figures are averaged
            per epoch beside the loss.
        save: ``(model, history) -> checkpoint folder``, called when an epoch's weights are kept;
            ``history[-1]`` is that epoch's record ``{"epoch", "train", "val"}``.
        keep: "best" (by validation loss) or "last".
    """

    name: str
    model: nn.Module
    example: Callable[[Demo, np.random.Generator, bool], Example]
    loss: Callable[[nn.Module, Example], tuple[torch.Tensor, Figures]]
    save: Callable[[nn.Module, list[dict]], Path]
    keep: str = "best"

    def __post_init__(self) -> None:
        if self.keep not in KEEP_RULES:
            raise ValueError(f"unknown keep rule {self.keep!r}; accepted: {', '.join(KEEP_RULES)}")


@dataclass
class FitResult:
    """One model's training record.

    Fields:
        model: the task's name.
        best_epoch, best_loss, best_metrics: the kept checkpoint's epoch, loss and figures
            (validation ones where there were validation demos, else training ones).
        history: per epoch ``{"epoch", "train": figures, "val": figures}``, means over examples.
        seconds: wall time so far, validation and checkpoints included.
        checkpoint: the kept checkpoint's folder.
        samples: training examples seen.
        train_seconds: wall time of the training passes alone.
    """

    model: str
    best_epoch: int = -1
    best_loss: float = math.inf
    best_metrics: dict = field(default_factory=dict)
    history: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    checkpoint: str = ""
    samples: int = 0
    train_seconds: float = 0.0

    @property
    def seconds_per_sample(self) -> float:
        return self.train_seconds / max(self.samples, 1)


def seeded_model(seed: int, build: Callable[[], Model]) -> Model:
    """``build()`` right after seeding torch with ``seed``: a model's initial weights depend on the
    seed alone, and the torch draws of its training follow from there."""
    torch.manual_seed(seed)
    return build()


def mean_figures(records: Sequence[Figures]) -> Figures:
    """Per key, the mean over ``records`` ({} for none)."""
    return {k: float(np.mean([r[k] for r in records])) for k in records[0]} if records else {}


def fit(task: FitTask[Demo, Example], train: Sequence[Demo], val: Sequence[Demo], config: FitConfig, seed: int,
        progress: bool = True, on_epoch: Callable[[FitResult], None] | None = None) -> FitResult:
    """Train ``task.model`` on fresh examples of ``train`` each epoch; keep (save) its checkpoint by
    ``task.keep``; ``on_epoch(record so far)`` runs after every epoch (e.g. to rewrite a summary)."""
    if task.keep == "last" and config.reset_to_best:
        raise ValueError("a task that keeps the last checkpoint cannot reset to the best: set reset_to_best off")
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    val_examples = [task.example(d, np.random.default_rng([seed, i]), False) for i, d in enumerate(val)]
    opt = torch.optim.AdamW(task.model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    result = FitResult(task.name)
    keeper = _Keeper(task, config.reset_to_best)
    total = config.epochs * len(train) * config.samples_per_demo
    with tqdm(total=total, desc=f"train {task.name}", disable=not progress, unit="sample") as bar:
        for epoch in range(config.epochs):
            order = [train[i] for i in rng.permutation(len(train))] * config.samples_per_demo
            epoch_start = time.perf_counter()
            train_stats = mean_figures(_train_epoch(task, order, rng, opt, config, bar))
            result.train_seconds += time.perf_counter() - epoch_start
            result.samples += len(order)
            val_stats = mean_figures(_evaluate(task, val_examples))
            result.history.append({"epoch": epoch, "train": train_stats, "val": val_stats})
            keeper.after_epoch(result)
            result.seconds = time.perf_counter() - start
            bar.set_postfix(_postfix(result, task.keep))
            if on_epoch is not None:
                on_epoch(result)
    return result


def _train_epoch(task: FitTask, order: Sequence, rng: np.random.Generator, opt: torch.optim.Optimizer,
                 config: FitConfig, bar: tqdm) -> list[Figures]:
    """One pass over ``order``: a step every ``batch_size`` examples and after the last one."""
    model = task.model
    model.train()
    records = []
    opt.zero_grad(set_to_none=True)
    for i, demo in enumerate(order):
        loss, parts = task.loss(model, task.example(demo, rng, True))
        (loss / config.batch_size).backward()
        records.append({"loss": loss.item(), **parts})
        if (i + 1) % config.batch_size == 0 or i + 1 == len(order):
            if config.grad_clip:
                nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
            opt.step()
            opt.zero_grad(set_to_none=True)
        bar.update(1)
    return records


def _evaluate(task: FitTask, examples: Sequence) -> list[Figures]:
    task.model.eval()
    with torch.no_grad():
        return [{"loss": loss.item(), **parts} for loss, parts in (task.loss(task.model, ex) for ex in examples)]


class _Keeper:
    """Decides after each epoch whether its weights are kept, saves them, and (``reset_to_best``)
    holds a copy of the best weights to return to after a worse epoch."""

    def __init__(self, task: FitTask, reset_to_best: bool) -> None:
        self.task = task
        self.reset_to_best = reset_to_best
        self.best_state: dict[str, torch.Tensor] | None = None

    def after_epoch(self, result: FitResult) -> None:
        record = result.history[-1]
        train_stats, val_stats = record["train"], record["val"]
        score = val_stats["loss"] if val_stats else train_stats["loss"]
        if self.task.keep == "last" or score < result.best_loss or not val_stats:
            result.best_epoch, result.best_loss, result.best_metrics = record["epoch"], score, val_stats or train_stats
            result.checkpoint = str(self.task.save(self.task.model, result.history))
            if self.reset_to_best:
                self.best_state = {k: v.detach().clone() for k, v in self.task.model.state_dict().items()}
        elif self.reset_to_best and self.best_state is not None:
            self.task.model.load_state_dict(self.best_state)


def _postfix(result: FitResult, keep: str) -> dict[str, object]:
    record = result.history[-1]
    postfix: dict[str, object] = {"loss": f"{record['train']['loss']:.4f}",
                                  "val": f"{record['val'].get('loss', float('nan')):.4f}"}
    if keep == "best":
        postfix["best"] = result.best_epoch
    return postfix
