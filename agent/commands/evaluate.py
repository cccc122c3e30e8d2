"""`agent eval skill ...` and `agent eval e2e ...`: success rates of single skills and of whole
instructions, judged by the world's success checks."""

from __future__ import annotations

import argparse
from pathlib import Path

from agent.commands.common import (
    SPLITS,
    UsageError,
    add_fanout_args,
    add_seed_args,
    fanout_config,
    non_negative_float,
    positive_int,
    seeds_of,
    write_json,
)


def register(sub: argparse._SubParsersAction) -> None:
    ev = sub.add_parser("eval", help="evaluate skills (and later the whole agent)")
    ev_sub = ev.add_subparsers(dest="eval_command", metavar="WHAT", required=True)
    from agent.skill_eval import SKILLS

    skill = ev_sub.add_parser(
        "skill", help="success rate of one heuristic skill with a 95%% interval",
        description="Run episodes of one skill in seeded apartments; the world's success checks judge them.")
    skill.add_argument("name", choices=SKILLS, help="the skill to evaluate")
    add_seed_args(skill, seed=100, episodes=10)
    skill.add_argument("--split", choices=SPLITS, default="unseen")
    skill.add_argument("--no-detector-noise", action="store_true", help="a perfect detector (default: noise on)")
    skill.add_argument("--json", type=Path, default=None, help="write the summary and every episode here")
    add_fanout_args(skill)
    skill.set_defaults(handler=eval_skill)

    e2e = ev_sub.add_parser(
        "e2e", help="end-to-end success on multi-step instructions with 95%% intervals",
        description="Run every task of the task set in seeded apartments with ground-truth or inferred plans; "
                    "the world's success checks judge the ground-truth plan's goal.")  # fmt: skip
    e2e.add_argument("--plans", choices=("gt", "inferred"), default="gt")
    e2e.add_argument("--split", choices=SPLITS, default="unseen")
    add_seed_args(e2e, seed=100, episodes=3, per="per task")
    e2e.add_argument("--tasks", type=Path, default=None, help="task file (default: the shipped task set)")
    e2e.add_argument("--task", action="append", default=[], metavar="ID", help="only these task ids (repeatable)")
    e2e.add_argument("--skill-set", choices=("heuristic", "heuristic+slap"), default="heuristic+slap",
                     help="heuristic only, or heuristic plus learned SLAP skills (default)")
    e2e.add_argument("--models", type=Path, default=None,
                     help="trained SLAP models for heuristic+slap (default: the shipped skills/slap/checkpoints)")
    e2e.add_argument("--no-detector-noise", action="store_true", help="a perfect detector (default: noise on)")
    e2e.add_argument("--json", type=Path, default=None, help="write the summary and every episode here")
    add_fanout_args(e2e)
    e2e.set_defaults(handler=eval_e2e)

    slap = ev_sub.add_parser(
        "slap", help="success of the learned SLAP skills (and the monolithic baseline) with 95%% intervals",
        description="Run each learned skill from its expert's start states in seeded apartments; the world's "
                    "success checks judge them. Prints success per skill, the interaction predictor's distance "
                    "error and its latency.")  # fmt: skip
    slap.add_argument("--skills", default="all", help="all, or a comma-separated list of trained skills")
    slap.add_argument("--models", type=Path, default=None,
                      help="`agent train slap --out` folder (default: the shipped skills/slap/checkpoints)")
    slap.add_argument("--split", choices=SPLITS, default="unseen")
    add_seed_args(slap, seed=100, episodes=10, per="per skill")
    slap.add_argument("--policies", default="slap",
                      help="comma-separated: slap, monolithic (the ablation), peract (default slap)")
    slap.add_argument("--baseline", action="store_true", help="shorthand for --policies slap,monolithic")
    slap.add_argument("--no-detector-noise", action="store_true", help="a perfect detector (default: noise on)")
    slap.add_argument("--threads", type=positive_int, default=1, help="torch threads (default 1)")
    slap.add_argument("--wheel-grip", type=non_negative_float, default=None, metavar="KV",
                      help="the base wheels' sideways grip, N s/m (StretchConfig.base_lateral_kv, "
                           "default its default; 0: off, as the shipped baselines' demos were collected)")
    slap.add_argument("--json", type=Path, default=None, help="write the table and every episode here")
    add_fanout_args(slap)
    slap.set_defaults(handler=eval_slap)


def _header(what: str, split: str, seeds: range, detector_noise: bool, extra: str = "") -> str:
    from agent.seeds import block_label

    block = block_label(split, seeds)
    return (f"eval {what}: seeds {seeds.start}:{seeds.stop} ({len(seeds)}), split {split}, block {block}"
            f"{extra}, detector noise {'on' if detector_noise else 'off'}")


def _show_failures(counts: dict[str, int], title: str = "failures by kind") -> None:
    if counts:
        print(f"{title}: " + ", ".join(f"{k} x{v}" for k, v in counts.items()))


def _verdict(record: dict) -> str:
    return "ok  " if record["success"] else ("skip" if not record["valid"] else "FAIL")


def _why(record: dict, split: str, width: int) -> str:
    """What a finished episode's line says of its failure: the reason on dev seeds; on the test
    block only the kind (and the failed step), since test episodes are counted, never opened."""
    from agent.seeds import in_test_block

    if not in_test_block(split, record["seed"]):
        return record["reason"][:width]
    step = record.get("failed_step") or ""
    return f"{step}: {record['kind']}" if step and record["kind"] else record["kind"]


def eval_skill(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from agent.fanout import fingerprint, run_jobs
    from agent.skill_eval import SkillEpisodes, SkillEvalConfig, record_from_dict, summarize

    seeds = seeds_of(args)
    fan = fanout_config(args)
    config = SkillEvalConfig(skill=args.name, split=args.split, detector_noise=not args.no_detector_noise)
    runner = SkillEpisodes(config)
    described = {"skill": args.name, "split": args.split, "detector_noise": config.detector_noise}

    def report(record: dict) -> None:
        tqdm.write(f"  seed {record['seed']:5d} {_verdict(record)} {record['target']:28s} "
                   f"{record['wall_seconds']:6.1f} s  {_why(record, args.split, 110)}")

    print(_header(args.name, args.split, seeds, config.detector_noise))
    rows = run_jobs(runner, runner.jobs(seeds), fan, fingerprint(described), report, label=args.name)
    records = [record_from_dict(r) for r in rows]
    summary = summarize(records)
    low, high = summary["ci95"]
    print(f"{args.name}: {summary['successes']}/{summary['valid']} = {summary['success_rate']:.0%} "
          f"(95% CI {low:.0%}-{high:.0%}) over {summary['valid']} valid of {summary['episodes']} episodes; "
          f"mean {summary['mean_sim_seconds']:.1f} s simulated, {summary['mean_wall_seconds']:.1f} s wall; "
          f"collisions in {summary['collisions']} episodes")
    _show_failures(summary["failures_by_kind"])
    _show_failures(summary["invalid_by_kind"], "invalid episodes")
    if args.json:
        from agent.seeds import block_label

        write_json(args.json, {"config": {**described, "seeds": [seeds.start, seeds.stop],
                                          "block": block_label(args.split, seeds)},
                               "summary": summary, "episodes": rows})
    return 0


def eval_e2e(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from agent.e2e import E2EConfig, E2EEpisodes, record_from_dict, summarize
    from agent.eval_tasks import load_plan_tasks
    from agent.fanout import fingerprint, run_jobs
    from agent.skill_choice import SkillChoice

    seeds = seeds_of(args)
    fan = fanout_config(args)
    try:
        tasks = load_plan_tasks(args.tasks)
    except (OSError, ValueError) as err:
        raise UsageError(f"cannot use the task file: {err}") from None
    known = {t.id for t in tasks}
    unknown = sorted(set(args.task) - known)
    if unknown:
        raise UsageError(f"unknown task id(s) {', '.join(unknown)}; the task file has: {', '.join(sorted(known))}")
    tasks = [t for t in tasks if not args.task or t.id in args.task]
    if args.skill_set == "heuristic":
        choice = SkillChoice(learned=False)
    else:
        from agent.skill_choice import slap_folder

        choice = SkillChoice(slap_checkpoints=None if args.models is None else str(args.models))
        try:
            if slap_folder(choice) is None:
                raise ValueError("no trained SLAP models are shipped yet; train them with `agent train slap` and "
                                 "pass --models, or use --skill-set heuristic")
        except ValueError as err:
            raise UsageError(str(err)) from None
    config = E2EConfig(plans=args.plans, split=args.split, detector_noise=not args.no_detector_noise,
                       skills=choice)
    runner = E2EEpisodes(config, tasks)
    described = {"plans": args.plans, "split": args.split, "skill_set": args.skill_set,
                 "models": None if args.models is None else str(args.models),
                 "detector_noise": config.detector_noise, "tasks": [t.id for t in tasks]}

    def report(record: dict) -> None:
        tqdm.write(f"  {record['task']:24s} seed {record['seed']:5d} {_verdict(record)} "
                   f"{record['wall_seconds']:6.1f} s  {_why(record, args.split, 100)}")

    print(_header("e2e", args.split, seeds, config.detector_noise,
                  f", {len(tasks)} tasks, plans {args.plans}, skills {args.skill_set}"))
    rows = run_jobs(runner, runner.jobs(seeds), fan, fingerprint(described), report, label="e2e")
    summary = summarize([record_from_dict(r) for r in rows])
    for task_id, rate in summary["by_task"].items():
        low, high = rate["ci95"]
        print(f"{task_id:24s} {rate['successes']}/{rate['valid']} valid (95% CI {low:.0%}-{high:.0%})")
    overall = summary["overall"]
    low, high = overall["ci95"]
    print(f"overall: {overall['successes']}/{overall['valid']} = {overall['success_rate']:.0%} "
          f"(95% CI {low:.0%}-{high:.0%}) over {overall['valid']} valid of {overall['episodes']} episodes; "
          f"median {summary['median_wall_seconds']:.0f} s wall per episode")
    _show_failures(summary["failures_by_kind"], "failed episodes by what ended them")
    _show_failures(summary["failed_attempts_by_kind"], "failed attempts by verb and kind")
    if args.json:
        from agent.seeds import block_label

        write_json(args.json, {"config": {**described, "seeds": [seeds.start, seeds.stop],
                                          "block": block_label(args.split, seeds)},
                               "summary": summary, "episodes": rows})
    return 0


def eval_slap(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from agent.fanout import fingerprint, run_jobs
    from agent.skill_choice import DEFAULT_SLAP_CHECKPOINTS
    from agent.slap_eval import SlapEpisodes, SlapEvalConfig, episode_from_dict, load_policies, summarize
    from worlds.experts import EXPERTS
    from worlds.stretch import StretchConfig

    seeds = seeds_of(args)
    fan = fanout_config(args)
    args.models = args.models or DEFAULT_SLAP_CHECKPOINTS
    names = list(dict.fromkeys([p.strip() for p in args.policies.split(",") if p.strip()]
                               + (["monolithic"] if args.baseline else [])))
    unknown_policies = sorted(set(names) - {"slap", "monolithic", "peract"})
    if unknown_policies or not names:
        raise UsageError(f"unknown --policies {', '.join(unknown_policies) or '(none)'}; "
                         "accepted: slap, monolithic, peract")
    try:
        policies = load_policies(args.models, names, args.threads)
    except (OSError, ValueError) as err:
        raise UsageError(f"cannot load trained models from {args.models}: {err}") from None
    trained = sorted(set.intersection(*(set(p.skills) for p in policies.values())) & set(EXPERTS))
    wanted = trained if args.skills == "all" else [s.strip() for s in args.skills.split(",") if s.strip()]
    unknown = sorted(set(wanted) - set(trained))
    if unknown or not wanted:
        raise UsageError(f"no trained skill(s) {', '.join(unknown) or '(none given)'}; "
                         f"{args.models} has: {', '.join(trained) or 'none'}")
    robot = StretchConfig() if args.wheel_grip is None else StretchConfig(base_lateral_kv=args.wheel_grip)
    config = SlapEvalConfig(split=args.split, detector_noise=not args.no_detector_noise, robot=robot)
    runner = SlapEpisodes(config, args.models, names, args.threads, policies)
    described = {"split": args.split, "models": str(args.models), "detector_noise": config.detector_noise,
                 "wheel_grip": robot.base_lateral_kv, "policies": names}

    def report(e: dict) -> None:
        err = f"{e['ipm_error_cm']:5.1f} cm" if e["ipm_error_cm"] is not None else "    -   "
        tqdm.write(f"  {e['skill']:18s} {e['model']:10s} seed {e['seed']:5d} {_verdict(e)} p_I err {err} "
                   f"{e['wall_seconds']:6.1f} s  {_why(e, args.split, 90)}")

    print(_header("slap", args.split, seeds, config.detector_noise,
                  f", {len(wanted)} skills, policies {', '.join(names)}"))
    rows = run_jobs(runner, runner.jobs(wanted, seeds), fan, fingerprint(described), report, label="slap")
    summary = summarize([episode_from_dict(r) for r in rows])
    print(f"\n{'skill':18s} {'model':10s} {'success':>9s} {'95% CI':>12s} {'IPM err':>9s} {'latency':>9s}  failures")
    for skill, models in summary["by_skill"].items():
        for model, row in models.items():
            low, high = row["ci95"]
            err = f"{row['ipm_error_cm']:.1f} cm" if row["ipm_error_cm"] is not None else "-"
            lat = f"{row['median_latency_ms']:.0f} ms" if row["median_latency_ms"] is not None else "-"
            kinds = ", ".join(f"{k} x{v}" for k, v in row["failures_by_kind"].items())
            print(f"{skill:18s} {model:10s} {row['successes']:>3d}/{row['valid']:<3d}   "
                  f"{low:>5.0%}-{high:<5.0%} {err:>9s} {lat:>9s}  {kinds}")
    for model, row in summary["overall"].items():
        print(f"average over {row['skills']} skills, {model}: {row['mean_success_rate']:.0%} "
              f"({row['valid']} valid episodes)")
        _show_failures(row["failures_by_kind"], f"  {model} failures by kind")
    if args.json:
        from agent.seeds import block_label

        write_json(args.json, {"config": {**described, "seeds": [seeds.start, seeds.stop],
                                          "block": block_label(args.split, seeds)},
                               "summary": summary, "episodes": rows})
    return 0
