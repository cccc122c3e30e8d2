"""`agent bench ...`: measured benchmarks. Each takes --json PATH and prints what it measured."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agent.commands.common import SPLITS, positive_int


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
