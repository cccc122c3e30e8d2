"""Heuristic skills: search and goto, top-down pick, place on a surface, take from the person."""

from skills.base import SkillRegistry


def heuristic_registry() -> SkillRegistry:
    """A registry with every heuristic skill, keyed by its SKILLS.md verb."""
    from skills.heuristic.goto import GotoSkill
    from skills.heuristic.pick import PickUpSkill, TakeFromHumanSkill
    from skills.heuristic.place import PlaceOnSkill

    return SkillRegistry([GotoSkill(), PickUpSkill(), PlaceOnSkill(), TakeFromHumanSkill()])
