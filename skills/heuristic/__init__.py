"""Heuristic skills: search and goto, top-down pick, place on a surface, take from the person, and
opening hinged doors (for some arguments of a verb that is otherwise learned)."""

from skills.base import SkillRegistry


def heuristic_registry() -> SkillRegistry:
    """A registry with every heuristic skill, keyed by its SKILLS.md verb."""
    from skills.heuristic.goto import GotoSkill
    from skills.heuristic.pick import PickUpSkill, TakeFromHumanSkill
    from skills.heuristic.place import PlaceOnSkill

    return SkillRegistry([GotoSkill(), PickUpSkill(), PlaceOnSkill(), TakeFromHumanSkill()])


def argument_heuristics() -> dict:
    """Heuristic skills that serve a verb for some arguments only (``skill.handles(argument)``),
    keyed by verb: open_object on hinged doors."""
    from skills.heuristic.doors import OpenHingedDoorSkill

    return {"open_object": OpenHingedDoorSkill()}
