"""Heuristic skills: search and goto, top-down pick, place on a surface, take from the person, hand
over to the person, pour into a container, wipe a surface's stain, and
opening, closing and filling hinged-door receptacles and filling open drawers (for some arguments
of a verb that is otherwise learned)."""

from skills.base import SkillRegistry


def heuristic_registry() -> SkillRegistry:
    """A registry with every heuristic skill, keyed by its docs/SKILLS.md verb."""
    from skills.heuristic.goto import GotoSkill
    from skills.heuristic.handover import HandOverSkill
    from skills.heuristic.pick import PickUpSkill, TakeFromHumanSkill
    from skills.heuristic.place import PlaceOnSkill
    from skills.heuristic.pour import PourIntoSkill
    from skills.heuristic.wipe import WipeSkill

    return SkillRegistry([GotoSkill(), PickUpSkill(), PlaceOnSkill(), TakeFromHumanSkill(), HandOverSkill(),
                          PourIntoSkill(), WipeSkill()])


def argument_heuristics() -> dict:
    """Heuristic skills that serve a verb for some arguments only (``skill.handles(argument)``),
    keyed by verb: open_object, close_object and place_in on hinged-door receptacles, place_in
    on open drawers."""
    from skills.heuristic.doors import CloseHingedDoorSkill, OpenHingedDoorSkill
    from skills.heuristic.place_in import PlaceInSkill

    return {"open_object": OpenHingedDoorSkill(), "close_object": CloseHingedDoorSkill(), "place_in": PlaceInSkill()}
