"""What fanning episodes out costs and gains: end-to-end episodes per hour in this process, on
one Ray worker and on N, the same episodes each time.

    agent bench fanout --seeds 100:102 --workers 1,2

Each configuration runs every (task, seed) of the end-to-end evaluation with ground-truth plans
from a cold start (Ray started, workers imported and their models loaded), so the wall time is
what a user waits for. The records of all configurations must agree, episode for episode (wall
times aside): the benchmark says where they do not.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from agent.e2e import E2EConfig, E2EEpisodes
from agent.eval_tasks import PlanTask
from agent.fanout import FanoutConfig, run_jobs


@dataclass(frozen=True)
class FanoutRun:
    """One configuration's result: how it ran, its wall seconds and episodes per hour."""

    label: str
    workers: int
    ray: bool
    episodes: int
    wall_seconds: float

    @property
    def episodes_per_hour(self) -> float:
        return 3600.0 * self.episodes / self.wall_seconds if self.wall_seconds > 0 else 0.0


def without_times(value):
    """A record with every wall-clock field left out, for comparing runs."""
    if isinstance(value, dict):
        return {k: without_times(v) for k, v in value.items() if k not in ("wall_seconds", "latency_ms")}
    if isinstance(value, list):
        return [without_times(v) for v in value]
    return value


def measure(config: E2EConfig, tasks: list[PlanTask], seeds: range, workers: list[int],
            progress: bool = False) -> tuple[list[FanoutRun], list[str]]:
    """Run the episodes in this process, then on a local Ray with each number of ``workers``.
    Returns the runs and the keys of episodes whose records differ from the in-process run."""
    plans: list[tuple[str, FanoutConfig]] = [("in process", FanoutConfig(workers=1, progress=progress))]
    plans += [(f"Ray, {n} worker{'s' if n > 1 else ''}", FanoutConfig(workers=n, force_ray=True, progress=progress))
              for n in workers]
    runs, reference, differ = [], None, set()
    for label, fan in plans:
        runner = E2EEpisodes(config, tasks)
        jobs = runner.jobs(seeds)
        t0 = time.perf_counter()
        rows = run_jobs(runner, jobs, fan, "", label=label)
        wall = time.perf_counter() - t0
        runs.append(FanoutRun(label, fan.workers or 1, not fan.in_process, len(rows), wall))
        stripped = {r["key"]: without_times(r) for r in rows}
        if reference is None:
            reference = stripped
        else:
            differ |= {k for k in reference if reference[k] != stripped.get(k)}
    return runs, sorted(differ)
