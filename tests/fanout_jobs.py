"""Runners for the fan-out tests: plain Python jobs, cheap enough to run on a local Ray."""

from __future__ import annotations

import os
import random

from agent.fanout import Job

CRASH = "crash"
RAISE = "raise"
INTERRUPT = "interrupt"


class SquareRunner:
    """A job (n, what) squares n; "raise" raises, "crash" kills the worker's process, "interrupt"
    is a Ctrl-C. `start` counts how many times a process loaded its 'model'."""

    def __init__(self) -> None:
        self.model = None

    def __getstate__(self) -> dict:
        return {"model": None}

    def start(self) -> None:
        if self.model is None:
            self.model = {"pid": os.getpid(), "loads": 1}
        else:
            self.model["loads"] += 1

    def run(self, job: Job) -> dict:
        n, what = job.args
        if what == RAISE:
            raise ZeroDivisionError(f"job {n} divides by zero")
        if what == CRASH:
            os._exit(3)
        if what == INTERRUPT:
            raise KeyboardInterrupt
        # What a pure episode looks like: its randomness seeded from the job alone.
        noise = random.Random(n).random()
        return {"key": job.key, "n": n, "square": n * n, "noise": noise, "success": n % 2 == 0,
                "pid": self.model["pid"], "loads": self.model["loads"], "nice": os.nice(0)}

    def failed(self, job: Job, error: str) -> dict:
        return {"key": job.key, "n": job.args[0], "success": False, "error": error}


def jobs(spec: list[tuple[int, str]]) -> list[Job]:
    return [Job(f"n/{n}", (n, what)) for n, what in spec]
