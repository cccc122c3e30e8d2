"""Scripted experts: ground truth in, keyframe plans out (with success checks, the only readers of
ground truth besides the detector's sensor model). See `worlds.experts.base`.

    expert = expert_for("open_fridge")
    info = expert.setup(world, rng)          # constructed start state, robot at a standoff
    plan = expert.plan(world, rng, info)     # keyframes in the base frame at the skill's start
    ...execute the plan through the controllers (skills.slap.execution)...
    expert.success(world)                    # the world's success check
"""

from __future__ import annotations

from worlds.experts.base import Expert, ExpertPlan
from worlds.experts.containers import PLACE_IN_BASKET, PLACE_IN_BOWL, TakeLemon
from worlds.experts.doors import CloseDoor, OpenDoor
from worlds.experts.drawers import CloseDrawer, OpenDrawer
from worlds.experts.handover import HandOver
from worlds.experts.place import PlaceInDrawer, PlaceInFridge
from worlds.experts.pour import PourIntoBowl
from worlds.experts.take import TakeBottle
from worlds.experts.wipe import WipeTable

_ALL: tuple[Expert, ...] = (
    OpenDoor("fridge"), PlaceInFridge(), CloseDoor("fridge"),
    OpenDrawer("top drawer"), OpenDrawer("bottom drawer"), CloseDrawer(), PlaceInDrawer(),
    OpenDoor("cabinet"), CloseDoor("cabinet"),
    TakeBottle(),
    TakeLemon(), PLACE_IN_BOWL, PLACE_IN_BASKET,
    PourIntoBowl(), HandOver(), WipeTable(),
)
EXPERTS: dict[str, Expert] = {e.skill: e for e in _ALL}


def expert_for(skill: str) -> Expert:
    try:
        return EXPERTS[skill]
    except KeyError:
        raise KeyError(f"no expert for skill {skill!r}; accepted: {', '.join(EXPERTS)}") from None


__all__ = ["EXPERTS", "Expert", "ExpertPlan", "expert_for"]
