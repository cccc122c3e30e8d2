"""`agent eval skill ...` and `agent eval e2e ...`: success rates of single skills and of whole
instructions, judged by the world's success checks."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agent.commands.common import SPLITS, non_negative_float, non_negative_int, positive_int


def register(sub: argparse._SubParsersAction) -> None:
    ev = sub.add_parser("eval", help="evaluate skills (and later the whole agent)")
    ev_sub = ev.add_subparsers(dest="eval_command", metavar="WHAT", required=True)
    from agent.skill_eval import SKILLS

    skill = ev_sub.add_parser(
        "skill", help="success rate of one heuristic skill with a 95%% interval",
        description="Run episodes of one skill in seeded apartments; the world's success checks judge them.")
    skill.add_argument("name", choices=SKILLS, help="the skill to evaluate")
    skill.add_argument("--episodes", type=positive_int, default=10)
    skill.add_argument("--split", choices=SPLITS, default="unseen")
    skill.add_argument("--seed", type=non_negative_int, default=0, help="first episode seed")
    skill.add_argument("--no-detector-noise", action="store_true", help="a perfect detector (default: noise on)")
    skill.add_argument("--json", type=Path, default=None, help="write the summary and every episode here")
    skill.add_argument("--records", type=Path, default=None,
                       help="append each episode to this JSONL file as it finishes")
    skill.set_defaults(handler=eval_skill)

    e2e = ev_sub.add_parser(
        "e2e", help="end-to-end success on multi-step instructions with 95%% intervals",
        description="Run every task of the task set in seeded apartments with ground-truth or inferred plans; "
                    "the world's success checks judge the ground-truth plan's goal.")  # fmt: skip
    e2e.add_argument("--plans", choices=("gt", "inferred"), default="gt")
    e2e.add_argument("--split", choices=SPLITS, default="unseen")
    e2e.add_argument("--episodes", type=positive_int, default=3, help="seeds per task (default 3)")
    e2e.add_argument("--seed", type=non_negative_int, default=100, help="first seed (default 100)")
    e2e.add_argument("--tasks", type=Path, default=None, help="task file (default: the shipped task set)")
    e2e.add_argument("--task", action="append", default=[], metavar="ID", help="only these task ids (repeatable)")
    e2e.add_argument("--skill-set", choices=("heuristic", "heuristic+slap"), default="heuristic+slap",
                     help="heuristic only, or heuristic plus learned SLAP skills (default)")
    e2e.add_argument("--models", type=Path, default=None,
                     help="trained SLAP models for heuristic+slap (default: the shipped skills/slap/checkpoints)")
    e2e.add_argument("--no-detector-noise", action="store_true", help="a perfect detector (default: noise on)")
    e2e.add_argument("--json", type=Path, default=None, help="write the summary and every episode here")
    e2e.add_argument("--records", type=Path, default=None, help="append each episode to this JSONL file")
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
    slap.add_argument("--episodes", type=positive_int, default=10, help="seeds per skill (default 10)")
    slap.add_argument("--seed", type=non_negative_int, default=100, help="first seed (default 100)")
    slap.add_argument("--policies", default="slap",
                      help="comma-separated: slap, monolithic (the ablation), peract (default slap)")
    slap.add_argument("--baseline", action="store_true", help="shorthand for --policies slap,monolithic")
    slap.add_argument("--no-detector-noise", action="store_true", help="a perfect detector (default: noise on)")
    slap.add_argument("--threads", type=positive_int, default=1, help="torch threads (default 1)")
    slap.add_argument("--wheel-grip", type=non_negative_float, default=None, metavar="KV",
                      help="the base wheels' sideways grip, N s/m (StretchConfig.base_lateral_kv, "
                           "default its default; 0: off, as the shipped baselines' demos were collected)")
    slap.add_argument("--json", type=Path, default=None, help="write the table and every episode here")
    slap.set_defaults(handler=eval_slap)


def eval_skill(args: argparse.Namespace) -> int:
    from agent.skill_eval import SkillEvalConfig, evaluate, record_dict

    config = SkillEvalConfig(skill=args.name, split=args.split, detector_noise=not args.no_detector_noise)
    if args.records:
        args.records.parent.mkdir(parents=True, exist_ok=True)

    def report(record, wall: float) -> None:
        verdict = "ok  " if record.success else ("skip" if not record.valid else "FAIL")
        print(f"  seed {record.seed:3d} {verdict} {record.target:28s} {wall:6.1f} s  {record.reason}", flush=True)
        if args.records:
            with args.records.open("a") as f:
                f.write(json.dumps(record_dict(record)) + "\n")

    print(f"eval {args.name}: {args.episodes} episodes, split {args.split}, "
          f"detector noise {'on' if config.detector_noise else 'off'}")
    records, summary = evaluate(config, args.episodes, args.seed, report)
    low, high = summary["ci95"]
    print(f"{args.name}: {summary['successes']}/{summary['valid']} = {summary['success_rate']:.0%} "
          f"(95% CI {low:.0%}-{high:.0%}); mean {summary['mean_sim_seconds']:.1f} s simulated, "
          f"{summary['mean_wall_seconds']:.1f} s wall; collisions in {summary['collisions']} episodes")
    if summary["failure_reasons"]:
        print("failure reasons: " + ", ".join(f"{k} x{v}" for k, v in summary["failure_reasons"].items()))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"config": {"skill": args.name, "split": args.split,
                                                    "detector_noise": config.detector_noise,
                                                    "episodes": args.episodes, "seed": args.seed},
                                         "summary": summary, "episodes": [record_dict(r) for r in records]},
                                        indent=2))
    return 0


def eval_e2e(args: argparse.Namespace) -> int:
    from agent.e2e import E2EConfig, load_tasks, record_dict, run_episode, summarize
    from agent.errors import UsageError
    from agent.skill_choice import SkillChoice

    try:
        tasks = load_tasks(args.tasks)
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
    planner = None
    if args.plans == "inferred":
        from planner.llm_planner import Planner

        planner = Planner()
    if args.records:
        args.records.parent.mkdir(parents=True, exist_ok=True)
    print(f"eval e2e: {len(tasks)} tasks x {args.episodes} seeds from {args.seed}, plans {args.plans}, "
          f"split {args.split}, skills {args.skill_set}, detector noise {'on' if config.detector_noise else 'off'}")
    records = []
    for task in tasks:
        for seed in range(args.seed, args.seed + args.episodes):
            record = run_episode(config, task, seed, planner)
            records.append(record)
            verdict = "ok  " if record.success else ("skip" if not record.valid else "FAIL")
            print(f"  {task.id:24s} seed {seed:3d} {verdict} {record.wall_seconds:6.1f} s  {record.reason[:100]}",
                  flush=True)
            if args.records:
                with args.records.open("a") as f:
                    f.write(json.dumps(record_dict(record)) + "\n")
    summary = summarize(records)
    for task_id, rate in summary["by_task"].items():
        low, high = rate["ci95"]
        print(f"{task_id:24s} {rate['successes']}/{rate['valid']} valid (95% CI {low:.0%}-{high:.0%})")
    overall = summary["overall"]
    low, high = overall["ci95"]
    print(f"overall: {overall['successes']}/{overall['valid']} = {overall['success_rate']:.0%} "
          f"(95% CI {low:.0%}-{high:.0%}); median {summary['median_wall_seconds']:.0f} s wall per episode")
    if summary["failures_by_verb"]:
        print("failed attempts by verb: " + ", ".join(f"{k} x{v}" for k, v in summary["failures_by_verb"].items()))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"config": {"plans": args.plans, "split": args.split,
                                                    "skill_set": args.skill_set, "episodes": args.episodes,
                                                    "seed": args.seed, "detector_noise": config.detector_noise},
                                         "summary": summary, "episodes": [record_dict(r) for r in records]},
                                        indent=2))
    return 0


def eval_slap(args: argparse.Namespace) -> int:
    from agent.errors import UsageError
    from agent.skill_choice import DEFAULT_SLAP_CHECKPOINTS
    from agent.slap_eval import SlapEvalConfig, episode_dict, run_episode, summarize
    from skills.slap.policy import MonolithicBaselinePolicy, SlapPolicy
    from worlds.experts import EXPERTS
    from worlds.stretch import StretchConfig

    args.models = args.models or DEFAULT_SLAP_CHECKPOINTS
    names = [p.strip() for p in args.policies.split(",") if p.strip()] + (["monolithic"] if args.baseline else [])
    loaders = {"slap": SlapPolicy, "monolithic": MonolithicBaselinePolicy}
    unknown_policies = sorted(set(names) - {"slap", "monolithic", "peract"})
    if unknown_policies or not names:
        raise UsageError(f"unknown --policies {', '.join(unknown_policies) or '(none)'}; "
                         "accepted: slap, monolithic, peract")
    policies = {}
    try:
        for name in dict.fromkeys(names):
            if name == "peract":
                from skills.baselines.peract_policy import PerActPolicy

                policies[name] = PerActPolicy(args.models, threads=args.threads)
            else:
                policies[name] = loaders[name](args.models, threads=args.threads)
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
    episodes = []
    for skill in wanted:
        for seed in range(args.seed, args.seed + args.episodes):
            for model, policy in policies.items():
                e = run_episode(config, skill, seed, policy, model)
                episodes.append(e)
                verdict = "ok  " if e.success else ("skip" if not e.valid else "FAIL")
                err = f"{e.ipm_error_cm:5.1f} cm" if e.ipm_error_cm is not None else "    -   "
                print(f"  {skill:18s} {model:10s} seed {seed:3d} {verdict} p_I err {err} {e.wall_seconds:6.1f} s  "
                      f"{e.reason[:90]}", flush=True)
    summary = summarize(episodes)
    print(f"\n{'skill':18s} {'model':10s} {'success':>9s} {'95% CI':>12s} {'IPM err':>9s} {'latency':>9s}")
    for skill, models in summary["by_skill"].items():
        for model, row in models.items():
            low, high = row["ci95"]
            err = f"{row['ipm_error_cm']:.1f} cm" if row["ipm_error_cm"] is not None else "-"
            lat = f"{row['median_latency_ms']:.0f} ms" if row["median_latency_ms"] is not None else "-"
            print(f"{skill:18s} {model:10s} {row['successes']:>3d}/{row['valid']:<3d}   "
                  f"{low:>5.0%}-{high:<5.0%} {err:>9s} {lat:>9s}")
    for model, row in summary["overall"].items():
        print(f"average over {row['skills']} skills, {model}: {row['mean_success_rate']:.0%}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"config": {"split": args.split, "episodes": args.episodes,
                                                    "seed": args.seed, "models": str(args.models),
                                                    "detector_noise": config.detector_noise,
                                                    "wheel_grip": robot.base_lateral_kv},
                                         "summary": summary, "episodes": [episode_dict(e) for e in episodes]},
                                        indent=2))
    return 0
