"""Dump what the plan-reasoning functions answer over many plans, one JSON line per case.

The verb table (`planner.verbs`) replaced per-module verb lists; this script is how that was
shown to change nothing. It calls only names that exist before and after the table (hands-free
order, resume, state after, continuations, recovery cases and drafts, gripper problems, goal
conditions, the executor's deliveries and whole runs with failing fake skills, the learned
skills' names and state updates), so one run against each checkout gives two files that must
be identical:

    PYTHONPATH=/path/to/old/checkout .venv/bin/python tests/verb_behaviour.py --out old.jsonl
    PYTHONPATH=. .venv/bin/python tests/verb_behaviour.py --out new.jsonl
    cmp old.jsonl new.jsonl

The cases: plans of the planner dataset (every split by default, ``--per-family`` of each of
the 16 families, spread over the split files), random plans over a few nouns of every role (including
plans no planner would write: a place with nothing held, an opening twice), and a recovery case
of each dataset plan. ``tests/test_verb_behaviour.py`` pins a digest of a small sample.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import random
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from agent.executor import Executor, ExecutorConfig, PlannerReplanner, ResumeReplanner, note_delivery, resume_plan
from agent.goals import goal_conditions
from agent.resume_baseline import resumed, state_of
from planner.grammar import Plan, SkillCall, plan_from_lines, plan_problems
from planner.grounding import Grounding
from planner.recovery import (
    FAILURE_KINDS,
    Recovery,
    continuation,
    drafted_recovery,
    gripper_problem,
    recovery_case,
    state_after,
)
from planner.scheduling import hands_free
from planner.vocabulary import Verb
from skills.base import ExecutionState, SkillRegistry, SkillResult
from skills.failures import FailureKind

RANDOM_NOUNS = ("bottle", "cup", "cup of candies", "sponge", "fridge", "top drawer", "table", "sink", "bowl",
                "human", "kitchen counter")
KINDS_FOR_RUNS = (FailureKind.NOT_FOUND, FailureKind.GRASP_LOST, FailureKind.GRASP_MISSED, FailureKind.NO_ROOM,
                  FailureKind.NOT_OPEN, None)


def dataset_plans(files: Iterable[Path], per_family: int) -> list[tuple[str, Plan]]:
    """Up to ``per_family`` plans of each family, spread evenly over the dataset ``files``."""
    by_family: dict[int, list[tuple[str, list[str]]]] = {}
    for path in files:
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines()):
            row = json.loads(line)
            by_family.setdefault(int(row["family"]), []).append((f"{path.stem}:{number}", row["plan"]))
    chosen = []
    for family in sorted(by_family):
        rows = by_family[family]
        stride = max(1, len(rows) // per_family)
        chosen += [(name, plan_from_lines(lines)) for name, lines in rows[::stride][:per_family]]
    return chosen


def random_call(rng: random.Random, typed: bool) -> SkillCall:
    """A random call; ``typed``: one whose noun suits its verb (the executor's checks pass it)."""
    while True:
        call = SkillCall(rng.choice(list(Verb)), rng.choice(RANDOM_NOUNS))
        if not typed or not plan_problems(Plan((call,))):
            return call


def random_plans(count: int, seed: int) -> list[tuple[str, Plan]]:
    """``count`` random plans of 1 to 10 calls, every other one typed (see `random_call`)."""
    rng = random.Random(seed)
    plans = []
    for n in range(count):
        typed = n % 2 == 0
        calls = tuple(random_call(rng, typed) for _ in range(rng.randint(1, 10)))
        plans.append((f"{'typed' if typed else 'random'}:{n}", Plan(calls)))
    return plans


def lines(plan: Iterable[SkillCall]) -> list[str]:
    return [str(c) for c in plan]


def recovery_json(r: Recovery) -> dict:
    return {"done": lines(r.done), "held": r.held, "opened": list(r.opened), "failed": str(r.failed), "kind": r.kind}


def state_json(s: ExecutionState) -> dict:
    return {"held": s.held, "opened": sorted(s.opened), "delivered": [[k, list(v)] for k, v in s.delivered.items()]}


def random_state(plan: Plan, rng: random.Random) -> ExecutionState:
    """A state a replan could start from: something held or not, some receptacles open, and
    deliveries recorded by the executor's own rule (in a random order of objects)."""
    nouns = sorted({c.arg for c in plan} | set(RANDOM_NOUNS[:4]))
    state = ExecutionState(held=rng.choice([None, *nouns]), opened=set(rng.sample(nouns, rng.randint(0, 3))))
    for call in rng.sample(list(plan), min(len(plan), 4)):
        note_delivery(state, call, rng.choice([None, *nouns]))
    return state


# --- whole executor runs with fake skills --------------------------------------------------------

@dataclass
class Script:
    """Which attempts fail (by overall attempt number) and with which kind; every call is logged."""

    fail: dict[int, FailureKind | None]
    log: list[str] = field(default_factory=list)


class FakeSkill:
    """Succeeds unless the script says this attempt fails; on success it updates the state the way
    the real skills do (a fetch fills the gripper, a place or hand-over empties it, an opening
    and a closing mark the receptacle), written out here so the table is not used to check itself."""

    def __init__(self, verb: str, script: Script) -> None:
        self.verb, self.script = verb, script

    def run(self, ctx, argument: str) -> SkillResult:
        attempt = len(self.script.log)
        self.script.log.append(f"{self.verb}({argument})")
        if attempt in self.script.fail:
            kind = self.script.fail[attempt]
            return SkillResult(self.verb, argument, False, f"failed on purpose ({kind})", 0.0, 0.0, {}, kind=kind)
        state = ctx.state
        if self.verb in ("pick_up", "take_from_human"):
            state.held = argument
        elif self.verb in ("place_on", "place_in", "hand_over"):
            state.held = None
        elif self.verb == "open_object":
            state.opened.add(argument)
        elif self.verb == "close_object":
            state.opened.discard(argument)
        return SkillResult(self.verb, argument, True, "", 0.0, 0.0, {})


class FakeWorldModel:
    also_look_for: tuple[str, ...] = ()


@dataclass
class FakeContext:
    state: ExecutionState = field(default_factory=ExecutionState)
    world_model: FakeWorldModel = field(default_factory=FakeWorldModel)


class AnsweringPlanner:
    """A planner that can recover: its first plan is the case's, and its recovery answers are the
    rule's continuation or a random plan (which the replanner may refuse for the gripper)."""

    can_recover = True

    def __init__(self, plan: Plan, rng: random.Random) -> None:
        self.first, self.rng = plan, rng

    def plan(self, instruction: str) -> Plan:
        return self.first

    def recover(self, instruction: str, recovery: Recovery) -> Plan:
        if self.rng.random() < 0.5:
            run = list(hands_free(self.first))
            index = len(recovery.done)
            if index < len(run):
                return continuation(Plan(tuple(run)), index, recovery.kind)[1]
        return Plan(tuple(random_call(self.rng, typed=True) for _ in range(self.rng.randint(1, 8))))


def executor_run(plan: Plan, rng: random.Random, replanner_kind: str) -> dict:
    fail = {rng.randrange(len(plan) + 3): rng.choice(KINDS_FOR_RUNS) for _ in range(rng.randint(1, 3))}
    fail |= {k + 1: kind for k, kind in list(fail.items())}  # the retry fails too, so it replans
    script = Script(fail)
    replanner = ResumeReplanner(plan) if replanner_kind == "resume" else PlannerReplanner(AnsweringPlanner(plan, rng))
    verbs = [v.value for v in Verb]
    executor = Executor(SkillRegistry(FakeSkill(v, script) for v in verbs), ExecutorConfig(max_replans=3),
                        replanner=replanner, reobserve_fn=lambda ctx, call: None)
    ctx = FakeContext()
    try:
        report = executor.run(plan, ctx, instruction="do it")
    except ValueError as err:  # a replan the checks reject
        return {"rejected": str(err), "log": script.log, "state": state_json(ctx.state)}
    return {"plans": [lines(p) for p in report.plans], "planned": [lines(p) for p in report.planned],
            "log": script.log, "completed": report.completed, "stop": report.stop_reason,
            "state": state_json(ctx.state)}


# --- one case -------------------------------------------------------------------------------------

def plan_case(plan: Plan, rng: random.Random, runs: bool) -> dict:
    run = hands_free(plan)
    fetched = next((c.arg for c in plan if c.verb in (Verb.PICK_UP, Verb.TAKE_FROM_HUMAN)), "bottle")
    out: dict = {
        "hands_free": lines(run),
        "hands_free_held": {held: lines(hands_free(plan, held)) for held in (fetched, "cup")},
        "goals": [[c.kind, c.subject, c.target] for c in goal_conditions(plan)],
        "goals_run": [[c.kind, c.subject, c.target] for c in goal_conditions(run)],
        "gripper": [gripper_problem(plan, held) for held in (None, fetched, "cup")],
        "state_after": [list(map(_listed, state_after(list(run)[:k]))) for k in range(len(run) + 1)],
        "state_after_raw": [list(map(_listed, state_after(list(plan)[:k]))) for k in range(len(plan) + 1)],
        "problems": list(plan_problems(plan)),
        "grounded": [Grounding(frozenset(plan.args), person).allows(c) for person in (True, False) for c in plan],
    }
    continuations = []
    for index in range(len(run)):
        for kind in FAILURE_KINDS:
            recovery, answer = continuation(run, index, kind)
            continuations.append([recovery_json(recovery), lines(answer), lines(drafted_recovery(plan, recovery)),
                                  lines(resumed(plan, recovery)), state_json(state_of(recovery)),
                                  gripper_problem(answer, recovery.held)])
    out["continuations"] = continuations
    recovery, answer = recovery_case(run, rng)
    out["recovery_case"] = [recovery_json(recovery), lines(answer)]
    resumes = []
    for _ in range(3):
        state = random_state(plan, rng)
        resumes.append([state_json(state), lines(resume_plan(plan, state)), lines(resume_plan(run, state))])
    out["resume"] = resumes
    if runs and not out["problems"]:
        out["runs"] = [executor_run(plan, rng, kind) for kind in ("resume", "planner")]
    return out


def _listed(value):
    return list(value) if isinstance(value, tuple) else value


def learned_skill_case() -> dict:
    """The learned skills' names, masks, instructions and state updates for every verb."""
    from skills.slap.skill import INSTRUCTION, RECEIVER, VERB_PREFIX, SlapSkill, mask_target, skill_candidates

    out: dict = {"prefix": sorted(VERB_PREFIX.items()), "receiver": sorted(RECEIVER.items()),
                 "instruction": sorted(INSTRUCTION.items())}
    for verb in sorted(VERB_PREFIX):
        skill = SlapSkill(verb, policy=None)
        for argument in ("fridge", "top drawer", "bottle", "cup of candies"):
            ctx = FakeContext(ExecutionState(held="mug", opened={"cabinet", "fridge"}))
            skill._update_state(ctx, argument)
            out[f"{verb}({argument})"] = [skill_candidates(verb, argument), mask_target(verb, argument),
                                          state_json(ctx.state)]
    return out


def cases(files: Iterable[Path], per_family: int, random_count: int, runs_every: int) -> Iterator[tuple[str, dict]]:
    plans = dataset_plans(files, per_family) + random_plans(random_count, 7)
    for number, (name, plan) in enumerate(plans):
        yield name, plan_case(plan, random.Random(number), runs=number % runs_every == 0)
    yield "learned skills", learned_skill_case()


def case_lines(files: Iterable[Path], per_family: int, random_count: int, runs_every: int) -> Iterator[str]:
    for name, out in cases(files, per_family, random_count, runs_every):
        yield json.dumps({"case": name, "out": out}, sort_keys=True)


def digest(rows: Iterable[str]) -> str:
    sha = hashlib.sha256()
    for row in rows:
        sha.update(row.encode() + b"\n")
    return sha.hexdigest()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", type=Path, help="a folder of dataset JSONL files (default: the cached seed 0)")
    parser.add_argument("--split", action="append", help="only these split files (default: all)")
    parser.add_argument("--per-family", type=int, default=400)
    parser.add_argument("--random", type=int, default=3000, help="random plans")
    parser.add_argument("--runs-every", type=int, default=3, help="whole executor runs for every Nth plan")
    parser.add_argument("--out", type=Path, help="write the cases here, one JSON line each")
    parser.add_argument("--digest", action="store_true", help="print the sha256 of the cases' lines")
    args = parser.parse_args(argv)
    import planner

    print(f"code: {Path(planner.__file__).parent.parent}", file=sys.stderr)
    dataset = args.dataset
    if dataset is None:
        from planner.cache import dataset_dir

        dataset = dataset_dir(0)
    files = [dataset / f"{name}.jsonl" for name in args.split] if args.split else sorted(dataset.glob("*.jsonl"))
    rows = list(case_lines(files, args.per_family, args.random, args.runs_every))
    if args.out is not None:
        args.out.write_text("".join(row + "\n" for row in rows), encoding="utf-8")
        print(f"{len(rows)} cases -> {args.out}", file=sys.stderr)
    if args.digest:
        print(digest(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
