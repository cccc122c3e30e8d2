"""`agent bench ...`: measured benchmarks. Each takes --json PATH and prints what it measured."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agent.commands.common import SPLITS, positive_int, seed_block_range, write_json
from agent.commands.planner import add_model_args
from agent.errors import UsageError

# planner.llm_planner.EXAMPLE_SOURCES, written out: importing the planner loads torch (1.3 s).
EXAMPLE_CHOICES = ("structure", "similar", "oracle-family")


def register(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser("bench", help="run a benchmark")
    bench_sub = bench.add_subparsers(dest="bench_command", metavar="BENCHMARK", required=True)
    world = bench_sub.add_parser(
        "world", help="physics real-time factor, head-camera frames/s, world build time",
        description="Measure the simulator on full apartments: medians over several seeds and repeats.")
    world.add_argument("--seeds", type=positive_int, default=3, help="apartments to measure (default 3)")
    world.add_argument("--split", choices=SPLITS, default="seen")
    world.add_argument("--sim-seconds", type=float, default=10.0, help="simulated seconds per physics run")
    world.add_argument("--frames", type=positive_int, default=60, help="frames per render run")
    world.add_argument("--json", type=Path, default=None, help="also write the results here")
    world.set_defaults(handler=bench_world)

    fan = bench_sub.add_parser(
        "fanout", help="end-to-end episodes per hour in this process and on Ray workers",
        description="Run the same end-to-end episodes (ground-truth plans, heuristic + SLAP skills) in this "
                    "process, then on a local Ray with each --workers count, from a cold start each time; "
                    "print episodes per hour and check that every run wrote the same records.")
    fan.add_argument("--seeds", type=seed_block_range, default=range(100, 102), metavar="A:B",
                     help="seeds per task (default 100:102, dev)")
    fan.add_argument("--task", action="append", default=[], metavar="ID", help="only these task ids (repeatable)")
    fan.add_argument("--workers", default="1,2", help="comma-separated Ray worker counts (default 1,2)")
    fan.add_argument("--split", choices=SPLITS, default="unseen")
    fan.add_argument("--json", type=Path, default=None, help="also write the results here")
    fan.set_defaults(handler=bench_fanout)

    planner = bench_sub.add_parser(
        "planner", help="planner accuracy and latency: verb, noun, acc, task correctness, p50/p95",
        description="Plan the cases of a dataset split (or a case file in the docs/SKILLS.md format) and print the "
                    "paper's table overall and per task family.")  # fmt: skip
    planner.add_argument("--mode", choices=("icl", "lora"), default="lora")
    planner.add_argument("--split", choices=("test", "unseen-phrasing", "unseen-objects"), default="test",
                         help="split of the default dataset (default test)")
    planner.add_argument("--cases", type=Path, default=None, metavar="FILE.jsonl",
                         help="score this case file instead of a split")
    planner.add_argument("--limit", type=positive_int, default=None,
                         help="at most N cases, spread evenly over the families")
    planner.add_argument("--examples", choices=EXAMPLE_CHOICES, default="structure",
                         help="icl: examples retrieved by the instruction's structure (its nouns replaced by their "
                              "roles) or as written, or the paper's setting of examples from the case's family")
    planner.add_argument("--shots", type=positive_int, default=5, help="icl: examples per prompt (default 5)")
    planner.add_argument("--seed", type=int, default=0, help="seeds the choice of cases (default 0)")
    planner.add_argument("--data", type=Path, default=None,
                         help="a folder from `agent dataset generate` (default: the cached default dataset)")
    planner.add_argument("--precision", choices=("auto", "bf16", "fp32"), default="auto",
                         help="inference precision (default auto: bf16 where the CPU runs it natively, else fp32)")
    planner.add_argument("--no-draft", action="store_true",
                         help="decode every decision instead of verifying a retrieved plan guess (same plans, slower)")
    planner.add_argument("--recovery", action="store_true",
                         help="score replanning: each case's plan fails at a random call and the planner "
                              "is asked for the calls left (lora only)")
    planner.add_argument("--baseline", choices=("oracle-resume",), default=None,
                         help="with --recovery: score the replanning used before recovery cases instead of a "
                              "model (each case's gold plan cut to what is left by resume_plan)")
    add_model_args(planner)
    planner.add_argument("--json", type=Path, default=None, help="also write the results (and every case) here")
    planner.set_defaults(handler=bench_planner)


def bench_world(args: argparse.Namespace) -> int:
    from worlds.benchmark import WorldBenchConfig, run_world_benchmark

    result = run_world_benchmark(WorldBenchConfig(seeds=args.seeds, split=args.split,
                                                  sim_seconds=args.sim_seconds, frames=args.frames))
    for line in result.report_lines():
        print(line)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result.as_dict(), indent=2))
    return 0


def bench_planner(args: argparse.Namespace) -> int:
    from planner.benchmark import CaseFileError, PlannerBenchConfig, run_planner_benchmark
    from planner.llm import ModelSetupError

    try:
        config = PlannerBenchConfig(
            mode=args.mode, split=args.split, cases=None if args.cases is None else str(args.cases),
            limit=args.limit, seed=args.seed, examples=args.examples, shots=args.shots, model=args.model,
            adapter=args.adapter, precision=args.precision, draft=not args.no_draft, threads=args.threads,
            data=None if args.data is None else str(args.data), recovery=args.recovery,
        )  # fmt: skip
        if args.baseline is not None and not args.recovery:
            raise UsageError("--baseline oracle-resume scores replanning: add --recovery")
        stand_in = None
        if args.baseline == "oracle-resume":
            from agent.resume_baseline import OracleResume
            from planner.benchmark import case_pool

            stand_in = OracleResume(case_pool(config)[0])
        result = run_planner_benchmark(config, planner=stand_in)
    except (CaseFileError, ModelSetupError, ValueError) as err:
        raise UsageError(str(err)) from None
    for line in result.report_lines():
        print(line)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result.as_dict(), indent=2))
    return 0


def bench_fanout(args: argparse.Namespace) -> int:
    import os

    from agent.e2e import E2EConfig
    from agent.eval_tasks import load_plan_tasks
    from agent.fanout_benchmark import measure
    from agent.skill_choice import SkillChoice

    try:
        workers = [int(w) for w in args.workers.split(",") if w.strip()]
    except ValueError:
        raise UsageError(f"--workers takes comma-separated counts such as 1,2; got {args.workers!r}") from None
    if not workers or min(workers) < 1:
        raise UsageError(f"--workers takes counts >= 1, got {args.workers!r}")
    tasks = load_plan_tasks()
    unknown = sorted(set(args.task) - {t.id for t in tasks})
    if unknown:
        raise UsageError(f"unknown task id(s) {', '.join(unknown)}; known: {', '.join(t.id for t in tasks)}")
    tasks = [t for t in tasks if not args.task or t.id in args.task]
    config = E2EConfig(plans="gt", split=args.split, skills=SkillChoice())
    print(f"bench fanout: {len(tasks)} tasks x seeds {args.seeds.start}:{args.seeds.stop}, {os.cpu_count()} CPUs; "
          f"in process, then Ray with {', '.join(map(str, workers))} worker(s)")
    runs, differ = measure(config, tasks, args.seeds, workers)
    base = runs[0].wall_seconds
    for run in runs:
        print(f"{run.label:18s} {run.episodes} episodes in {run.wall_seconds:7.1f} s wall: "
              f"{run.episodes_per_hour:6.1f} episodes/hour ({run.wall_seconds / base:.2f}x the in-process time)")
    print("records: the same in every run" if not differ else f"records differ: {', '.join(differ)}")
    if args.json:
        write_json(args.json, {"tasks": [t.id for t in tasks], "seeds": [args.seeds.start, args.seeds.stop],
                               "cpus": os.cpu_count(),
                               "runs": [{**vars(r), "episodes_per_hour": r.episodes_per_hour} for r in runs],
                               "records_differ": differ})
    return 0 if not differ else 1
