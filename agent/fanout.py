"""Episodes fanned out over worker processes on Ray, or run one by one in this process.

Every evaluation (`agent eval skill|slap|e2e`) and demonstration collection is a list of jobs,
each a pure function of (config, job) -> record, and an `EpisodeRunner` that knows how to run
one. This module runs the list:

- ``workers=1`` with no cluster address runs in this process and starts no Ray;
- ``workers=N`` starts a local Ray with N worker processes; ``ray_address`` joins a cluster
  started with ``ray start --head`` (every node with the same checkout, set up alike).
  Each worker is an actor that calls the runner's `start` once (the models load there, once
  per worker) and then runs one job at a time, so a crash is charged to the job it ran.

Records stream to a JSONL file as jobs finish, in whatever order they finish; with ``resume``
the jobs the file already holds are skipped. Every line carries the evaluation's fingerprint
(a hash of its configuration), so a file is never continued with another configuration.
A job that raises, and a worker process that dies, fail that job only: the runner turns the
error (with its traceback) into the job's record. Ctrl-C stops the workers and keeps every
finished record. A progress bar shows jobs done of all, successes so far and the time left.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from agent.errors import UsageError, traceback_text

# What every worker process needs in its environment: one thread each (the episodes, not the
# matrix products, are what runs in parallel), headless rendering, no network for models.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "TOKENIZERS_PARALLELISM": "false",
              "HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1"}


@dataclass(frozen=True)
class Job:
    """One episode to run: ``key`` is unique within the evaluation (and names its record);
    ``args`` is what the runner needs, plain and picklable."""

    key: str
    args: tuple


class EpisodeRunner(Protocol):
    """What runs the episodes of one evaluation. It must pickle (it travels to the workers)."""

    def start(self) -> None:
        """Load what every episode needs (models); called once per process before any job."""

    def run(self, job: Job) -> dict:
        """The job's record: JSON-ready, with ``key`` = job.key and a ``success`` flag."""

    def failed(self, job: Job, error: str) -> dict:
        """The job's record when it raised or its worker died; ``error`` holds the traceback."""


@dataclass(frozen=True)
class FanoutConfig:
    """How to run the jobs.

    Fields:
        workers: worker processes; None means 1 locally and one per CPU of a cluster joined
            with ``ray_address``. 1 with no address runs in this process.
        ray_address: a Ray cluster's address (``ray start --head`` prints it); None: local.
        records: the JSONL file records stream to (None: kept in memory only).
        resume: skip the jobs ``records`` already holds.
        progress: show a progress bar.
        force_ray: run on a local Ray even with one worker (to measure Ray's own cost).
    """

    workers: int | None = None
    ray_address: str | None = None
    records: Path | None = None
    resume: bool = False
    progress: bool = True
    force_ray: bool = False

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.resume and self.records is None:
            raise ValueError("resume needs a records file to resume from")

    @property
    def in_process(self) -> bool:
        return self.ray_address is None and (self.workers or 1) == 1 and not self.force_ray


def fingerprint(config: dict) -> str:
    """A short hash of an evaluation's configuration (a JSON-ready dict)."""
    text = json.dumps(config, sort_keys=True, default=str)
    return hashlib.blake2b(text.encode(), digest_size=6).hexdigest()


def error_line(error: str) -> str:
    """The last line of a traceback (``<type>: <message>``), for a failed job's reason."""
    lines = error.strip().splitlines()
    return lines[-1] if lines else "unknown error"


def safe_run(runner: EpisodeRunner, job: Job) -> dict:
    """``runner.run(job)``; an exception becomes the job's failed record instead of ending the run."""
    try:
        return runner.run(job)
    except KeyboardInterrupt:
        raise
    except Exception as err:  # noqa: BLE001 - one episode's bug must not discard the evaluation
        return runner.failed(job, traceback_text(err))


class RecordFile:
    """The records JSONL: read what a previous run finished, append what this one finishes."""

    def __init__(self, path: Path | None, stamp: str, resume: bool) -> None:
        self.path = path
        self.stamp = stamp
        self.done: dict[str, dict] = {}
        if path is None:
            return
        if path.exists() and not path.is_file():
            raise UsageError(f"--records {path} is not a file")
        rows = self._read(path) if path.is_file() else []
        if rows and not resume:
            raise UsageError(f"--records {path} already holds {len(rows)} episode(s); pass --resume to continue "
                             "it, or name another file")
        other = sorted({r.get("fingerprint") for r in rows} - {stamp}, key=str)
        if other:
            raise UsageError(f"--records {path} holds episodes of another configuration (fingerprint "
                             f"{', '.join(map(str, other))}, this one {stamp}); resume it with the command that "
                             "wrote it, or name another file")
        self.done = {r["key"]: r for r in rows}
        path.parent.mkdir(parents=True, exist_ok=True)

    @staticmethod
    def _read(path: Path) -> list[dict]:
        """Every complete record; a last line cut short by a crash is dropped from the file."""
        text = path.read_text()
        lines = text.splitlines(keepends=True)
        rows = []
        for n, line in enumerate(lines):
            try:
                row = json.loads(line)
                if not isinstance(row, dict) or "key" not in row:
                    raise ValueError("not a record")
            except ValueError:
                if n == len(lines) - 1 and not line.endswith("\n"):
                    path.write_text("".join(lines[:-1]))
                    break
                raise UsageError(f"--records {path} line {n + 1} is not an episode record") from None
            rows.append(row)
        return rows

    def write(self, record: dict) -> None:
        if self.path is None:
            return
        with self.path.open("a") as f:
            f.write(json.dumps({**record, "fingerprint": self.stamp}) + "\n")
            f.flush()


@contextmanager
def _progress(total: int, initial: int, successes: int, enabled: bool, label: str):
    from tqdm import tqdm

    bar = tqdm(total=total, initial=initial, desc=label, unit="ep", disable=not enabled, dynamic_ncols=True,
               file=sys.stderr)
    bar.set_postfix_str(f"{successes} ok")
    try:
        yield bar
    finally:
        bar.close()


def run_jobs(runner: EpisodeRunner, jobs: Sequence[Job], config: FanoutConfig, stamp: str,
             on_record: Callable[[dict], None] | None = None, label: str = "episodes",
             stop: Callable[[], bool] | None = None) -> list[dict]:
    """Run ``jobs`` (module docstring) and return every record, resumed ones included, in the
    order of ``jobs``. ``on_record`` hears each new record as it finishes; once ``stop()`` is
    true no job starts and those still running are abandoned."""
    keys = [j.key for j in jobs]
    wanted = set(keys)
    if len(wanted) != len(keys):
        raise ValueError("job keys must be unique")
    records = RecordFile(config.records, stamp, config.resume)
    results = {k: r for k, r in records.done.items() if k in wanted}
    todo = [j for j in jobs if j.key not in results]
    wins = sum(bool(r.get("success")) for r in results.values())
    with _progress(len(jobs), len(results), wins, config.progress, label) as bar:

        def finished(record: dict) -> None:
            nonlocal wins
            records.write(record)
            results[record["key"]] = record
            wins += bool(record.get("success"))
            if on_record is not None:
                on_record(record)
            bar.update(1)
            bar.set_postfix_str(f"{wins} ok")

        stop = stop or (lambda: False)
        if todo and not stop():
            if config.in_process:
                _run_here(runner, todo, finished, stop)
            else:
                _run_on_ray(runner, todo, config, finished, stop)
    return [results[k] for k in keys if k in results]


def _run_here(runner: EpisodeRunner, jobs: Iterable[Job], finished: Callable[[dict], None],
              stop: Callable[[], bool]) -> None:
    runner.start()
    for job in jobs:
        finished(safe_run(runner, job))
        if stop():
            return


class _Worker:
    """A Ray actor: one runner, started once, running one job at a time."""

    def __init__(self, runner: EpisodeRunner) -> None:
        self.runner = runner
        runner.start()

    def run(self, job: Job) -> dict:
        return safe_run(self.runner, job)


def _send_cluster_token() -> None:
    """Ray 2.60 clusters check a token by default (`ray start --head` writes ~/.ray/auth_token),
    and a driver joining one sends it only when told so before Ray is imported."""
    if "RAY_AUTH_MODE" not in os.environ and (
            "RAY_AUTH_TOKEN" in os.environ or (Path.home() / ".ray" / "auth_token").is_file()):
        os.environ["RAY_AUTH_MODE"] = "token"


def _ray_init(config: FanoutConfig) -> int:
    """Start or join Ray; the number of workers to use."""
    import ray

    env = dict(WORKER_ENV)
    env["MUJOCO_GL"] = os.environ.get("MUJOCO_GL", "egl")
    runtime_env: dict[str, Any] = {"env_vars": env}
    if config.ray_address is not None:
        try:
            ray.init(address=config.ray_address, runtime_env=runtime_env, log_to_driver=False,
                     logging_level=logging.WARNING)
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise UsageError(f"cannot join the Ray cluster at {config.ray_address}: {err}") from None
        return config.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
    # Ray lowers its workers' priority (nice 15) by default; here the workers are the work, so
    # they run at the priority the episodes would have in this process.
    os.environ.setdefault("RAY_worker_niceness", "0")
    ray.init(num_cpus=config.workers, include_dashboard=False, log_to_driver=False, runtime_env=runtime_env,
             logging_level=logging.ERROR)
    return config.workers or 1


def _run_on_ray(runner: EpisodeRunner, jobs: Sequence[Job], config: FanoutConfig,
                finished: Callable[[dict], None], stop: Callable[[], bool]) -> None:
    if config.ray_address is not None:
        _send_cluster_token()
    import ray
    from ray.exceptions import RayActorError, RayTaskError

    workers = _ray_init(config)
    Worker = ray.remote(num_cpus=1, max_restarts=0)(_Worker)
    try:
        queue = list(jobs)
        actors = [Worker.remote(runner) for _ in range(min(workers, len(queue)))]
        pending: dict = {}

        def submit(actor) -> None:
            if queue:
                job = queue.pop(0)
                pending[actor.run.remote(job)] = (actor, job)

        for actor in actors:
            submit(actor)
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            actor, job = pending.pop(ready[0])
            try:
                record = ray.get(ready[0])
            except RayActorError as err:
                record = runner.failed(job, f"the worker process died while running {job.key}: {err}")
                ray.kill(actor)
                actor = Worker.remote(runner)
            except RayTaskError as err:
                record = runner.failed(job, str(err))
            finished(record)
            if stop():
                return
            submit(actor)
    finally:
        ray.shutdown()
