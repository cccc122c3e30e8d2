"""`agent eval skill ...`: success rates of single skills, judged by the world's success checks."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agent.commands.common import SPLITS, non_negative_int, positive_int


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
