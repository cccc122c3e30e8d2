"""``agent train ...``: train learned skills from demonstrations.

``agent train slap`` trains SLAP's interaction predictor (pi_I) and relative action predictor
(pi_R), optionally the monolithic baseline, on the demo files (``*.h5``, `skills.slap.demos`)
under ``--demos``. Checkpoints are written to ``--out`` as they improve, so an interrupted run
keeps its best models so far. Bad input (no demo files, unknown skills, an unreadable file)
raises UsageError: exit code 2 with what was wrong and what is accepted.

``agent train peract`` trains the PerAct-style baseline (`skills.baselines`) on the same demos
with pi_I's augmentations and data volume, keeping its last epoch's checkpoint in OUT/peract.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from agent.commands.common import non_negative_int, positive_int
from agent.errors import UsageError

DEFAULT_OUT = Path("runs/slap")
MODEL_NAMES = ("interaction", "relative_action", "monolithic")


def _models(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in MODEL_NAMES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown model(s) {bad or [text]}; accepted: a comma-separated subset "
                                         f"of {', '.join(MODEL_NAMES)}")
    return names


def register(sub: argparse._SubParsersAction) -> None:
    group = sub.add_parser("train", help="train learned skills from demonstrations")
    commands = group.add_subparsers(dest="train_command", metavar="MODEL", required=True)
    slap = commands.add_parser(
        "slap", help="train SLAP's pi_I and pi_R (and optionally the monolithic baseline) on demo files",
        description="Train SLAP on the demo files (*.h5) under --demos. pi_I and pi_R are trained separately; "
                    "each keeps the checkpoint with the best validation loss (per skill, 20% of the demos are "
                    "held out where a skill has 3 or more). Output: OUT/interaction, OUT/relative_action, "
                    "OUT/monolithic (if asked for) and OUT/train_summary.json.")  # fmt: skip
    slap.add_argument("--skills", default="all", metavar="all|NAME[,NAME]",
                      help="skills to train on: all (default) or a comma-separated list of skill names in the demos")
    slap.add_argument("--demos", type=Path, required=True, metavar="DIR",
                      help="a folder searched recursively for demo files (*.h5), or one demo file")
    slap.add_argument("--models", type=_models, default=None,
                      metavar="NAME[,NAME]", help=f"which models to train (default interaction,relative_action; "
                                                  f"accepted: {', '.join(MODEL_NAMES)})")
    slap.add_argument("--config", type=Path, default=None, metavar="FILE.yaml",
                      help="SlapTrainConfig fields to override (nested mappings for the sub-configs, e.g. "
                           "'interaction_fit: {epochs: 60}'); the other flags override the file")
    slap.add_argument("--epochs", type=positive_int, default=None,
                      help="epochs for every model (default: pi_I 40, pi_R 100, monolithic 40)")
    slap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"checkpoint folder (default {DEFAULT_OUT})")
    slap.add_argument("--seed", type=non_negative_int, default=None,
                      help="seeds split, augmentation, weights (default 0)")
    slap.add_argument("--threads", type=positive_int, default=None,
                      help="torch threads (default 1: the 2 cores are shared)")
    slap.add_argument("--quiet", action="store_true", help="no progress bars")
    slap.set_defaults(handler=_train_slap)
    _register_peract(commands)


def _find_demo_files(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise UsageError(f"--demos {path} does not exist; give a folder of demo files (*.h5) or one demo file")
    files = sorted(path.glob("**/*.h5"))
    if not files:
        raise UsageError(f"no demo files (*.h5) found under --demos {path}; collect demonstrations first "
                         f"(files written by skills.slap.demos.DemoFile)")
    return files


def _load_config(path: Path | None):
    """SlapTrainConfig from a YAML mapping of its fields (defaults for what it leaves out)."""
    from skills.slap.training import SlapTrainConfig

    if path is None:
        return SlapTrainConfig()
    import yaml

    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        raise UsageError(f"--config {path}: cannot read it as YAML: {err}") from None
    if not isinstance(data, dict):
        raise UsageError(f"--config {path} must hold a mapping of SlapTrainConfig fields")
    fields = {f.name for f in dataclasses.fields(SlapTrainConfig)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise UsageError(f"--config {path}: unknown field(s) {unknown}; accepted: {', '.join(sorted(fields))}")
    try:
        return SlapTrainConfig(**data)
    except (TypeError, ValueError) as err:
        raise UsageError(f"--config {path}: {err}") from None


def _train_slap(args: argparse.Namespace) -> int:
    config = _load_config(args.config)  # bad settings fail before the demos are read
    demos, chosen, files = _chosen_demos(args)
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {args.out} exists and is not a folder")

    from skills.slap.training import train_slap

    overrides = {"models": args.models, "seed": args.seed, "threads": args.threads}
    config = dataclasses.replace(config, progress=not args.quiet,
                                 **{k: v for k, v in overrides.items() if v is not None})
    if args.epochs is not None:
        config = dataclasses.replace(
            config, interaction_fit=dataclasses.replace(config.interaction_fit, epochs=args.epochs),
            relative_fit=dataclasses.replace(config.relative_fit, epochs=args.epochs),
            monolithic_fit=dataclasses.replace(config.monolithic_fit, epochs=args.epochs))
    print(f"training {', '.join(config.models)} on {len(demos)} demos of {len(chosen)} skills "
          f"({', '.join(chosen)}) from {len(files)} file(s); seed {config.seed}, {config.threads} thread(s)")
    results = train_slap(demos, args.out, config, files=_file_records(files))
    for name, r in results.items():
        figures = ", ".join(f"{k} {v:.4g}" for k, v in r.best_metrics.items())
        print(f"{name}: best epoch {r.best_epoch}, loss {r.best_loss:.4g} ({figures}); {r.seconds:.0f} s "
              f"-> {r.checkpoint}")
    print(f"wrote {args.out}")
    return 0


# ---- agent train peract --------------------------------------------------------------------------

def _register_peract(commands: argparse._SubParsersAction) -> None:
    peract = commands.add_parser(
        "peract", help="train the PerAct-style voxel baseline on demo files (same data volume as SLAP's pi_I)",
        description="Train the PerAct baseline (skills.baselines.peract) on the demo files (*.h5) under --demos, "
                    "with pi_I's augmentations and data volume (40 epochs x 1 augmented scene per demo by "
                    "default). The last epoch's checkpoint is kept (PerAct's practice); the validation loss of "
                    "every epoch is recorded. Output: OUT/peract (checkpoint and train_summary.json).")  # fmt: skip
    peract.add_argument("--demos", type=Path, required=True, metavar="DIR",
                        help="a folder searched recursively for demo files (*.h5), or one demo file")
    peract.add_argument("--skills", default="all", metavar="all|NAME[,NAME]",
                        help="skills to train on: all (default) or a comma-separated list of skill names in the demos")
    peract.add_argument("--epochs", type=positive_int, default=None, help="epochs (default 40, as pi_I)")
    peract.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help=f"run folder; the checkpoint goes to OUT/peract (default {DEFAULT_OUT})")
    peract.add_argument("--seed", type=non_negative_int, default=None,
                        help="seeds split, augmentation, weights (default 0)")
    peract.add_argument("--threads", type=positive_int, default=None,
                        help="torch threads (default 1: the 2 cores are shared)")
    peract.add_argument("--grid-size", type=positive_int, default=None, metavar="N",
                        help="voxels per cube edge, a multiple of 5 (default 50: 3 cm voxels at 1.5 m; the paper: 100)")
    peract.add_argument("--side", type=float, default=None, metavar="M",
                        help="cube edge in metres (default 1.5, the paper's; door skills need about 2.0 to keep the "
                             "ends of a door's swing inside)")
    peract.add_argument("--quiet", action="store_true", help="no progress bar")
    peract.set_defaults(handler=_train_peract)


def _chosen_demos(args: argparse.Namespace):
    """(demos of the --skills asked for, chosen skill names, demo files), or UsageError; demos of
    the unseen split are refused before anything is written."""
    from skills.slap.demos import load_demos
    from skills.slap.training_demos import refuse_unseen

    files = _find_demo_files(args.demos)
    try:
        demos = load_demos(files)
    except (OSError, ValueError, KeyError) as err:
        raise UsageError(f"could not read the demo files under {args.demos}: {err}") from None
    if not demos:
        raise UsageError(f"the demo files under {args.demos} hold no episodes")
    available = sorted({d.skill for d in demos})
    if args.skills.strip() == "all":
        chosen = available
    else:
        chosen = sorted({s.strip() for s in args.skills.split(",") if s.strip()})
        unknown = [s for s in chosen if s not in available]
        if unknown or not chosen:
            raise UsageError(f"--skills: no demos of {unknown or [args.skills]} under {args.demos}; "
                             f"accepted: all, or a comma-separated list of {', '.join(available)}")
    demos = [d for d in demos if d.skill in chosen]
    try:
        refuse_unseen(demos)
    except ValueError as err:
        raise UsageError(f"--demos {args.demos}: {err}") from None
    return demos, chosen, files


def _file_records(files: list[Path]) -> list[dict]:
    """Each demo file's path, size and sha256, for the checkpoints' provenance."""
    import hashlib

    records = []
    for path in files:
        digest = hashlib.sha256()
        with path.open("rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
        records.append({"file": str(path), "bytes": path.stat().st_size, "sha256": digest.hexdigest()})
    return records


def _train_peract(args: argparse.Namespace) -> int:
    from skills.baselines.peract_training import PerActTrainConfig, train_peract

    config = PerActTrainConfig(progress=not args.quiet)
    if args.grid_size is not None or args.side is not None:
        grid = args.grid_size or config.voxels.grid_size
        try:
            side = config.voxels.side if args.side is None else args.side
            voxels = dataclasses.replace(config.voxels, grid_size=grid, side=side)
            config = dataclasses.replace(config, voxels=voxels,
                                         model=dataclasses.replace(config.model, grid_size=grid))
        except ValueError as err:
            raise UsageError(f"--grid-size / --side: {err}; accepted: a grid size that is a multiple of "
                             f"{config.model.patch_size} and a positive side in metres") from None
    overrides = {"seed": args.seed, "threads": args.threads}
    config = dataclasses.replace(config, **{k: v for k, v in overrides.items() if v is not None})
    if args.epochs is not None:
        config = dataclasses.replace(config, fit=dataclasses.replace(config.fit, epochs=args.epochs))
    demos, chosen, files = _chosen_demos(args)  # bad settings fail before the demos are read
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {args.out} exists and is not a folder")
    longest = max(d.num_keyframes for d in demos)
    if longest > config.model.max_keyframes:
        raise UsageError(f"a demo has {longest} keyframes; the PerAct model predicts at most "
                         f"{config.model.max_keyframes}")
    print(f"training peract on {len(demos)} demos of {len(chosen)} skills ({', '.join(chosen)}) from "
          f"{len(files)} file(s); seed {config.seed}, {config.threads} thread(s), {config.fit.epochs} epochs")
    r = train_peract(demos, args.out, config, files=_file_records(files))
    figures = ", ".join(f"{k} {v:.4g}" for k, v in (r.last_val or r.last_train).items())
    print(f"peract: last epoch {r.last_epoch} ({'validation' if r.last_val else 'training'}: {figures}); "
          f"{r.seconds:.0f} s, {r.seconds_per_sample:.2f} s per sample -> {r.checkpoint}")
    return 0
