"""Fan-out of episodes: serial and Ray runs agree, failures stay in their job, records resume."""

from __future__ import annotations

import json
import os

import pytest

from agent.errors import UsageError
from agent.fanout import FanoutConfig, fingerprint, run_jobs
from tests.fanout_jobs import CRASH, INTERRUPT, RAISE, SquareRunner, jobs


def _strip(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in ("pid", "loads", "error", "nice")} for r in rows]


def test_in_process_run_streams_records_and_keeps_the_jobs_order(tmp_path):
    path = tmp_path / "r.jsonl"
    heard = []
    rows = run_jobs(SquareRunner(), jobs([(3, ""), (1, ""), (2, "")]), FanoutConfig(records=path, progress=False),
                    "abc", heard.append)
    assert [r["n"] for r in rows] == [3, 1, 2] and [r["square"] for r in rows] == [9, 1, 4]
    assert [r["n"] for r in heard] == [3, 1, 2]
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert [line["key"] for line in lines] == ["n/3", "n/1", "n/2"]
    assert {line["fingerprint"] for line in lines} == {"abc"}
    # The model loaded once for the three jobs.
    assert {r["loads"] for r in rows} == {1}


def test_a_job_that_raises_fails_alone_with_its_traceback():
    rows = run_jobs(SquareRunner(), jobs([(1, ""), (2, RAISE), (4, "")]), FanoutConfig(progress=False), "x")
    assert [r["success"] for r in rows] == [False, False, True]
    assert "Traceback" in rows[1]["error"] and "ZeroDivisionError: job 2 divides by zero" in rows[1]["error"]
    assert rows[2]["square"] == 16


def test_resume_skips_finished_jobs_and_refuses_another_configuration(tmp_path):
    path = tmp_path / "r.jsonl"
    run_jobs(SquareRunner(), jobs([(1, ""), (2, "")]), FanoutConfig(records=path, progress=False), "abc")
    with pytest.raises(UsageError, match="--resume"):
        run_jobs(SquareRunner(), jobs([(1, "")]), FanoutConfig(records=path, progress=False), "abc")
    with pytest.raises(UsageError, match="another configuration"):
        run_jobs(SquareRunner(), jobs([(1, "")]), FanoutConfig(records=path, resume=True, progress=False), "def")
    ran = []
    rows = run_jobs(SquareRunner(), jobs([(1, RAISE), (2, RAISE), (3, "")]),
                    FanoutConfig(records=path, resume=True, progress=False), "abc", ran.append)
    # Jobs 1 and 2 are not run again (they would raise now); only 3 is.
    assert [r["n"] for r in ran] == [3]
    assert [r.get("square") for r in rows] == [1, 4, 9]
    assert len(path.read_text().splitlines()) == 3


def test_a_record_cut_short_by_a_crash_is_dropped_on_resume(tmp_path):
    path = tmp_path / "r.jsonl"
    run_jobs(SquareRunner(), jobs([(1, "")]), FanoutConfig(records=path, progress=False), "abc")
    path.write_text(path.read_text() + '{"key": "n/2", "n"')
    rows = run_jobs(SquareRunner(), jobs([(1, ""), (2, "")]), FanoutConfig(records=path, resume=True, progress=False),
                    "abc")
    assert [r["square"] for r in rows] == [1, 4]
    assert [json.loads(line)["key"] for line in path.read_text().splitlines()] == ["n/1", "n/2"]


def test_ctrl_c_keeps_every_finished_record(tmp_path):
    path = tmp_path / "r.jsonl"
    with pytest.raises(KeyboardInterrupt):
        run_jobs(SquareRunner(), jobs([(1, ""), (2, ""), (3, INTERRUPT), (4, "")]),
                 FanoutConfig(records=path, progress=False), "abc")
    assert [json.loads(line)["n"] for line in path.read_text().splitlines()] == [1, 2]


def test_a_stop_condition_ends_the_run_early():
    rows = run_jobs(SquareRunner(), jobs([(n, "") for n in range(6)]), FanoutConfig(progress=False), "x",
                    stop=lambda: False)
    assert len(rows) == 6
    seen = []
    rows = run_jobs(SquareRunner(), jobs([(n, "") for n in range(6)]), FanoutConfig(progress=False), "x",
                    seen.append, stop=lambda: len(seen) >= 2)
    assert [r["n"] for r in rows] == [0, 1]


def test_the_fingerprint_is_a_function_of_the_configuration():
    assert fingerprint({"a": 1, "b": [1, 2]}) == fingerprint({"b": [1, 2], "a": 1})
    assert fingerprint({"a": 1}) != fingerprint({"a": 2})


def test_two_ray_workers_give_the_serial_records_and_a_crash_fails_only_its_job():
    spec = [(0, ""), (1, ""), (2, CRASH), (3, ""), (4, RAISE), (5, ""), (6, "")]
    serial = run_jobs(SquareRunner(), jobs([s for s in spec if s[1] != CRASH]), FanoutConfig(progress=False), "x")
    parallel = run_jobs(SquareRunner(), jobs(spec), FanoutConfig(workers=2, progress=False), "x")
    assert [r["key"] for r in parallel] == [f"n/{n}" for n, _ in spec]
    crashed = parallel[2]
    assert not crashed["success"] and "worker process died" in crashed["error"]
    assert "ZeroDivisionError" in parallel[4]["error"]
    assert _strip([r for r in parallel if r["n"] != 2]) == _strip(serial)
    # Each worker process loaded its model once: no record saw a second load.
    assert {r["loads"] for r in parallel if "loads" in r} == {1}
    assert len({r["pid"] for r in parallel if "pid" in r}) >= 2
    # The workers run at this process's priority (Ray would lower it to nice 15).
    assert {r["nice"] for r in parallel if "nice" in r} == {os.nice(0)}


def test_a_skill_evaluation_on_two_workers_writes_the_serial_records(tmp_path):
    """The same episodes, episode for episode, whether they run here or on two Ray workers:
    every field but the wall-clock time agrees."""
    from agent.cli import main

    def records(path):
        return {r["key"]: {k: v for k, v in r.items() if k != "wall_seconds"}
                for r in map(json.loads, path.read_text().splitlines())}

    serial, parallel = tmp_path / "serial.jsonl", tmp_path / "parallel.jsonl"
    common = ["eval", "skill", "take_from_human", "--seeds", "101:103", "--quiet"]
    assert main([*common, "--records", str(serial)]) == 0
    assert main([*common, "--records", str(parallel), "--workers", "2"]) == 0
    one, two = records(serial), records(parallel)
    assert sorted(one) == ["take_from_human/101", "take_from_human/102"]
    assert one == two


@pytest.mark.slow
def test_jobs_run_on_a_cluster_started_with_ray_start(tmp_path):
    """`--ray-address` joins a cluster that `ray start --head` began (token authentication on,
    Ray's default), and the records are the serial ones."""
    import shutil
    import socket
    import subprocess
    import sys
    from pathlib import Path

    ray_cli = Path(sys.executable).with_name("ray")
    assert ray_cli.exists() or shutil.which("ray")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    subprocess.run([str(ray_cli), "start", "--head", "--num-cpus", "2", "--port", str(port),
                    "--node-ip-address", "127.0.0.1", "--include-dashboard", "false"], check=True,
                   capture_output=True)
    try:
        spec = [(n, "") for n in range(5)]
        serial = run_jobs(SquareRunner(), jobs(spec), FanoutConfig(progress=False), "x")
        cluster = run_jobs(SquareRunner(), jobs(spec), FanoutConfig(ray_address=f"127.0.0.1:{port}", progress=False),
                           "x")
        assert _strip(cluster) == _strip(serial)
    finally:
        subprocess.run([str(ray_cli), "stop"], capture_output=True)
