"""The planner's words for how a call failed, as a recovery case states them.

They are fewer than the skills' own failure kinds (`skills.failures.FailureKind`): the planner
imports nothing of the robot side, so the executor translates a skill's kind into one of these
words (`agent.executor.recovery_kind`). They live apart from `planner.recovery` because the
verb table (`planner.verbs`) names the failures each verb can meet, and recovery builds on
that table.
"""

from __future__ import annotations

NOT_FOUND = "not found"
UNREACHABLE = "unreachable"
BLOCKED = "blocked"
NO_ROOM = "no room"
GRASP_MISSED = "grasp missed"
GRASP_LOST = "grasp lost"
FAILED = "failed"
FAILURE_KINDS = (NOT_FOUND, UNREACHABLE, BLOCKED, NO_ROOM, GRASP_MISSED, GRASP_LOST, FAILED)
