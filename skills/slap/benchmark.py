"""SLAP speed figures on this CPU: pi_I / pi_R inference latency, parameter counts, training time.

Run ``python -m skills.slap.benchmark --threads 1 --json PATH``. Inputs are synthetic clouds
(`skills.slap.synthetic`) of ``points`` points with the default model and input configs, so the
figures are those of the shipped configuration; the instruction embedding is a fixed random
array (MiniLM's own time is reported by `SlapPolicy` as "embed"). The training estimate times
real optimizer steps (augmentation, preprocessing, forward, backward) per sample and scales them
to ``demos`` demos with the default epochs of `SlapTrainConfig`. With ``--models FOLDER`` it
also times a trained `SlapPolicy` on the same cloud: pi_I with every ensemble member, and pi_R
with the face fit of a face-aligned skill where the checkpoint has one.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from skills.slap.datasets import interaction_example, relative_example
from skills.slap.interaction import InteractionPredictor
from skills.slap.monolithic import MonolithicPolicy
from skills.slap.relative_action import RelativeActionPredictor
from skills.slap.synthetic import synthetic_demo
from skills.slap.training import SlapTrainConfig, _interaction_step, _relative_step


@dataclass(frozen=True)
class SlapBenchConfig:
    """Fields:
        points: cloud size for the latency runs.
        repeats: timed runs per figure (the median is reported), after 2 warm-up runs.
        threads: torch threads.
        demos: demos the training estimate is scaled to (e.g. 10 demos x 15 skills = 150).
        train_samples: optimizer samples timed per model for the estimate.
        seed: seeds the synthetic scene and the weights.
    """

    points: int = 8000
    repeats: int = 7
    threads: int = 1
    demos: int = 150
    train_samples: int = 6
    seed: int = 0

    def __post_init__(self) -> None:
        if min(self.points, self.repeats, self.threads, self.demos, self.train_samples) < 1:
            raise ValueError("points, repeats, threads, demos and train_samples must be >= 1")


def _timings_ms(fn, repeats: int) -> dict[str, float]:
    """Median and min of ``repeats`` timed runs after 2 warm-ups: on shared cores the median says
    what a caller gets, the min what the code costs on an idle core."""
    for _ in range(2):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return {"median": statistics.median(times), "min": min(times)}


def _params(model: torch.nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def trained_policy_latency(folder: Path, config: SlapBenchConfig) -> dict:
    """pi_I (all members) and pi_R (the first face-aligned skill, else the first skill) of the
    trained models in ``folder`` on the synthetic cloud, preprocessing and face fit included."""
    from skills.slap.policy import SlapPolicy

    torch.set_num_threads(config.threads)
    policy = SlapPolicy(folder, threads=config.threads)
    demo = synthetic_demo(config.seed, points=config.points)
    language = np.random.default_rng(config.seed).normal(size=384).astype(np.float32)
    aligned = sorted(policy.alignment.fallback_yaw) if policy.alignment is not None else []
    skill = aligned[0] if aligned else sorted(policy.skills)[0]
    k = policy.skills[skill]
    return {"folder": str(folder), "pi_I_members": len(policy.interaction_members), "relative_action_skill": skill,
            "face_aligned": bool(aligned),
            "latency_ms": {
                "interaction_with_preprocessing": _timings_ms(
                    lambda: policy.predict_interaction(demo.cloud, language, demo.proprio), config.repeats),
                "relative_action_with_preprocessing": _timings_ms(
                    lambda: policy.predict_keyframes(demo.cloud, demo.interaction_point, language, demo.proprio, k,
                                                     skill=skill), config.repeats)}}


def run_slap_benchmark(config: SlapBenchConfig) -> dict:
    torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    train_config = SlapTrainConfig()
    demo = synthetic_demo(config.seed, points=config.points)
    language = np.random.default_rng(config.seed).normal(size=(10, 384)).astype(np.float32)
    rng = np.random.default_rng(config.seed)
    pi_i = InteractionPredictor(train_config.interaction).eval()
    pi_r = RelativeActionPredictor(train_config.relative_action).eval()
    mono = MonolithicPolicy(train_config.monolithic).eval()

    from skills.slap.inputs import crop_input, scene_input

    lang_t, proprio = torch.as_tensor(language), torch.as_tensor(demo.proprio)
    scene = scene_input(demo.cloud, train_config.scene_inputs, rng)

    def interaction_full():
        s = scene_input(demo.cloud, train_config.scene_inputs, np.random.default_rng(0))
        with torch.no_grad():
            pi_i(s.xyz, s.features, s.centres, lang_t, proprio)

    def relative_full():
        c = crop_input(demo.cloud, demo.interaction_point, train_config.crop_inputs, np.random.default_rng(0))
        with torch.no_grad():
            pi_r(c, lang_t[0], proprio, 3)

    results = {
        "config": config.__dict__, "load_average_1min": os.getloadavg()[0],
        "tokens": len(scene.centres), "voxel_size_m": scene.voxel_size,
        "params": {"interaction": _params(pi_i), "relative_action": _params(pi_r), "monolithic": _params(mono)},
        "latency_ms": {"interaction_with_preprocessing": _timings_ms(interaction_full, config.repeats),
                       "relative_action_with_preprocessing": _timings_ms(relative_full, config.repeats)},
    }

    # training: seconds per optimizer sample, then scaled
    def per_sample(model, make, step) -> float:
        model.train()
        opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
        times = []
        for i in range(config.train_samples + 1):
            t = time.perf_counter()
            loss, _ = step(model, make(np.random.default_rng(i)))
            loss.backward()
            opt.step()
            opt.zero_grad()
            times.append(time.perf_counter() - t)
        return statistics.median(times[1:])

    aug = train_config.scene_augment.transform()
    s_i = per_sample(pi_i, lambda r: interaction_example(demo, language, train_config.scene_inputs, aug, r),
                     lambda m, ex: _interaction_step(m, ex, train_config))
    s_r = per_sample(pi_r, lambda r: relative_example(demo, language, train_config.crop_inputs,
                                                      train_config.crop_augment, r),
                     lambda m, ex: _relative_step(m, ex, train_config))
    n_train = config.demos * (1 - train_config.val_fraction)
    n_val = config.demos * train_config.val_fraction
    fi, fr = train_config.interaction_fit, train_config.relative_fit
    # validation: a forward pass, ~1/3 of a training step
    est_i = fi.epochs * (n_train * fi.samples_per_demo * s_i + n_val * s_i / 3)
    est_r = fr.epochs * (n_train * fr.samples_per_demo * s_r + n_val * s_r / 3)
    results["train_seconds_per_sample"] = {"interaction": s_i, "relative_action": s_r}
    results["train_estimate_minutes"] = {"interaction": est_i / 60, "relative_action": est_r / 60,
                                         "total_pi_I_and_pi_R": (est_i + est_r) / 60,
                                         "epochs": {"interaction": fi.epochs, "relative_action": fr.epochs}}
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="SLAP latency, size and training-time figures on this CPU")
    parser.add_argument("--points", type=int, default=8000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--demos", type=int, default=150)
    parser.add_argument("--train-samples", type=int, default=6)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--models", type=Path, default=None,
                        help="also time the trained SlapPolicy in this folder (e.g. skills/slap/checkpoints)")
    args = parser.parse_args(argv)
    config = SlapBenchConfig(args.points, args.repeats, args.threads, args.demos, args.train_samples)
    result = run_slap_benchmark(config)
    if args.models is not None:
        result["trained_policy"] = trained_policy_latency(args.models, config)
    print(json.dumps(result, indent=2))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
