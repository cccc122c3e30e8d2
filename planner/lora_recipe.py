"""The shipped adapter's recipe: its LoRA stages trained one after the other by one command.

Why stages: a first stage learns first plans alone (``LoraTrainConfig``'s defaults, 600
steps); a second starts from it and spends half of its 200 steps on recovery cases (replanning
after a failure) at half the learning rate. Trained together from scratch, recovery cases
would take a share of every step from first plans; as a second stage they refine a planner
that already plans, and the held-out splits came out better than the first stage's alone
(BENCHMARKS.md, "Recovery cases and the two-stage adapter").

Why one command: `agent planner train` with no stage options has to reproduce the shipped
adapter. Each earlier stage trains into ``OUT/stage<k>/``, the next starts from there, and the
last writes the finished adapter to ``OUT`` (which removes the stage folders; their training
logs are kept as ``train_log_stage<k>.jsonl``, their settings in ``planner.json``'s ``init``).
Every stage is resumable, so running the command again after an interruption continues the
stage that was running and leaves the finished ones as they are.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from planner.cache import CaseRecord, Log, log_to_stderr
from planner.lora import LOG_FILE, LoraTrainConfig, TrainResult, finished_adapter, train_lora

RECOVERY_STAGE_STEPS = 200
RECOVERY_STAGE_LEARNING_RATE = 1e-3
RECOVERY_STAGE_SHARE = 0.5


@dataclass(frozen=True)
class RecipeResult:
    """What each stage did, in order (a stage finished before shows its recorded steps and time)."""

    out: Path
    stages: tuple[TrainResult, ...]

    @property
    def seconds(self) -> float:
        return sum(stage.seconds for stage in self.stages)

    @property
    def final_loss(self) -> float:
        return self.stages[-1].final_loss


def shipped_recipe(first: LoraTrainConfig | None = None) -> tuple[LoraTrainConfig, LoraTrainConfig]:
    """The shipped adapter's two stages; ``first`` (default: ``LoraTrainConfig()``) sets the run's
    common settings (seed, model, dataset, precision, checkpoint interval) for both."""
    first = first if first is not None else LoraTrainConfig()
    second = replace(first, steps=RECOVERY_STAGE_STEPS, learning_rate=RECOVERY_STAGE_LEARNING_RATE,
                     recovery_share=RECOVERY_STAGE_SHARE)  # fmt: skip
    return first, second


def stage_folder(out: Path, index: int) -> Path:
    """Where stage ``index`` (0-based, not the last) trains."""
    return Path(out) / f"stage{index + 1}"


def stage_log(index: int) -> str:
    """The name stage ``index``'s training log keeps in the finished adapter."""
    return f"train_log_stage{index + 1}.jsonl"


def chained(stages: Sequence[LoraTrainConfig], out: Path) -> list[LoraTrainConfig]:
    """``stages`` with each one after the first starting from the folder of the one before."""
    if not stages:
        raise ValueError("a recipe needs at least one stage")
    if stages[0].init_adapter is not None:
        raise ValueError("a recipe's first stage starts from a fresh adapter (init_adapter must be None)")
    out = Path(out)
    return [stages[0]] + [replace(stage, init_adapter=str(stage_folder(out, index)))
                          for index, stage in enumerate(stages[1:])]  # fmt: skip


def recorded_stages(out: Path, meta: dict[str, Any]) -> tuple[TrainResult, ...]:
    """A finished adapter's stages as its ``planner.json`` records them, first stage first (the
    earlier stages' final losses are not recorded: NaN)."""
    chain, level = [], meta
    while level is not None:
        chain.append(level)
        level = level.get("init")
    results = [TrainResult(out, level["steps_done"], level["steps_done"], level["seconds"], float("nan"))
               for level in reversed(chain[1:])]  # fmt: skip
    return (*results, TrainResult(out, meta["steps_done"], meta["steps_done"], meta["seconds"], meta["final_loss"]))


def train_recipe(
    stages: Sequence[LoraTrainConfig],
    out: Path,
    *,
    cases: Sequence[CaseRecord] | None = None,
    progress: bool = True,
    overwrite: bool = False,
    cache_root: Path | str | None = None,
    on_step: Callable[[int, float], None] | None = None,
    log: Log = log_to_stderr,
) -> RecipeResult:
    """Train ``stages`` in order into ``out`` (module docstring); resumable like ``train_lora``,
    whose ``on_step`` each stage calls with its own step count."""
    out = Path(out)
    configs = chained(stages, out)
    done = finished_adapter(out, configs[-1], overwrite, log)
    if done is not None:
        return RecipeResult(out, recorded_stages(out, done))
    results = []
    for index, config in enumerate(configs):
        last = index == len(configs) - 1
        folder = out if last else stage_folder(out, index)
        log(f"planner: stage {index + 1} of {len(configs)}: {config.steps} steps"
            f"{f', {config.recovery_share:.0%} recovery cases' if config.recovery_share else ''} -> {folder}")
        results.append(train_lora(config, folder, cases=cases, progress=progress, cache_root=cache_root,
                                  on_step=on_step, log=log))
        if not last:
            shutil.copy2(folder / LOG_FILE, out / stage_log(index))
    return RecipeResult(out, tuple(results))
