"""``agent run "INSTRUCTION"``: plan, execute on the simulated Stretch, and report the world's verdict.

Exit codes: 0 when the world's success checks say the task succeeded, 1 when it did not,
2 for bad input (the robot never moved), 130 when interrupted (the robot is stopped and the
recording is still written).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from agent.commands.common import SPLITS, non_negative_int, positive_int
from agent.errors import UsageError


def _skill_override(text: str) -> tuple[str, str]:
    verb, sep, impl = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected VERB=heuristic|slap, got {text!r}")
    return verb.strip(), impl.strip()


def register(sub: argparse._SubParsersAction) -> None:
    run = sub.add_parser(
        "run", help="carry out an instruction on the simulated Stretch",
        description="Plan the instruction with the LLM planner (or take --plan), check the plan against the skills "
                    "and the apartment, execute it step by step and print the world's verdict. Exit 0 only when "
                    "the task succeeded.")  # fmt: skip
    run.add_argument("instruction", nargs="?", default="", help='e.g. "put away the bottle"')
    run.add_argument("--seed", type=non_negative_int, default=0, help="apartment seed (default 0)")
    run.add_argument("--split", choices=SPLITS, default="seen", help="apartment split (default seen)")
    run.add_argument("--planner", choices=("lora", "icl"), default="lora", help="planner mode (default lora)")
    run.add_argument("--plan", type=Path, default=None, metavar="FILE",
                     help="skill code to run instead of planning (one call per line, # comments allowed)")
    run.add_argument("--record", type=Path, default=None, metavar="OUT.rrd", help="write a rerun recording")
    run.add_argument("--video", type=Path, default=None, metavar="OUT.mp4", help="write a third-person video")
    run.add_argument("--json", type=Path, default=None, metavar="PATH", help="write the episode record as JSON")
    run.add_argument("--no-detector-noise", action="store_true", help="a perfect detector (default: noise on)")
    run.add_argument("--retries", type=non_negative_int, default=1, help="retries per failed step (default 1)")
    run.add_argument("--replans", type=non_negative_int, default=1, help="replans per run (default 1)")
    run.add_argument("--skill", type=_skill_override, action="append", default=[], metavar="VERB=IMPL",
                     help="choose heuristic or slap for a verb (repeatable)")
    run.add_argument("--models", type=Path, default=None, metavar="DIR",
                     help="trained SLAP models (default: skills/slap/checkpoints when it has them)")
    run.add_argument("--heuristic-only", action="store_true", help="use no learned skill at all")
    run.add_argument("--threads", type=positive_int, default=1, help="torch threads for the planner (default 1)")
    run.set_defaults(handler=_run)


def _check_output(path: Path | None, suffix: str, flag: str) -> None:
    if path is None:
        return
    if path.suffix != suffix:
        raise UsageError(f"{flag} must name a {suffix} file, got {path}")
    if path.exists() and path.is_dir():
        raise UsageError(f"{flag} {path} is a folder")
    path.parent.mkdir(parents=True, exist_ok=True)


def _config(args: argparse.Namespace):
    from agent.episode import BadTaskInput, TaskConfig
    from agent.executor import ExecutorConfig
    from agent.skill_choice import SkillChoice

    _check_output(args.record, ".rrd", "--record")
    _check_output(args.video, ".mp4", "--video")
    _check_output(args.json, ".json", "--json")
    plan_text = None
    if args.plan is not None:
        try:
            plan_text = args.plan.read_text()
        except (OSError, UnicodeDecodeError) as err:
            raise UsageError(f"cannot read the plan file {args.plan}: {err}") from None
    try:
        return TaskConfig(instruction=args.instruction, seed=args.seed, split=args.split, plan_text=plan_text,
                          detector_noise=not args.no_detector_noise,
                          executor=ExecutorConfig(retries=args.retries, max_replans=args.replans),
                          skills=SkillChoice(dict(args.skill), None if args.models is None else str(args.models),
                                             learned=not args.heuristic_only),
                          record=args.record, video=args.video)
    except (BadTaskInput, ValueError) as err:
        raise UsageError(str(err)) from None


def _planner(args: argparse.Namespace):
    import torch

    from planner.llm import ModelSetupError
    from planner.llm_planner import Planner, PlannerConfig

    torch.set_num_threads(args.threads)
    try:
        return Planner(PlannerConfig(mode=args.planner))
    except (ModelSetupError, ValueError) as err:
        raise UsageError(str(err)) from None


def _print_plan(plan, round_: int) -> None:
    title = "plan" if round_ == 0 else f"new plan (replan {round_})"
    print(f"{title}:")
    for i, line in enumerate(plan.lines(), start=1):
        print(f"  {i}. {line}")
    sys.stdout.flush()


def _print_outcome(outcome, total: dict) -> None:
    r = outcome.result
    retry = f" (retry {outcome.attempt})" if outcome.attempt else ""
    status = "ok" if r.success else f"FAILED: {r.reason}"
    print(f"[{outcome.index + 1}] {outcome.call}{retry} ... {status}  "
          f"(sim {r.sim_seconds:.1f} s, wall {r.wall_seconds:.1f} s)", flush=True)


def _write_json(path: Path | None, record) -> None:
    if path is None:
        return
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(record.to_dict(), indent=2))
    tmp.replace(path)


def _run(args: argparse.Namespace) -> int:
    from agent.episode import BadTaskInput, run_task

    config = _config(args)
    planner = _planner(args) if config.plan_text is None else None
    try:
        record = run_task(config, planner, on_plan=_print_plan, on_outcome=lambda o: _print_outcome(o, {}))
    except BadTaskInput as err:
        raise UsageError(str(err)) from None
    except KeyboardInterrupt as interrupt:
        record = getattr(interrupt, "record", None)
        if record is not None:
            _write_json(args.json, record)
        print("interrupted: the robot was stopped" + (f"; recording in {args.record}" if args.record else ""),
              file=sys.stderr)
        return 130
    for item in record.verdict:
        mark = "ok " if item["satisfied"] else "NOT"
        print(f"  {mark} {item['condition']}" + (f" ({item['reason']})" if item["reason"] else ""))
    if record.stop_reason:
        print(f"stopped: {record.stop_reason}")
    print(f"verdict: {'SUCCESS' if record.success else 'FAILURE'} ({record.sim_seconds:.0f} s simulated, "
          f"{record.wall_seconds:.0f} s wall)")
    _write_json(args.json, record)
    return 0 if record.success else 1
