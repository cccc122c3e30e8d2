"""place_in an open drawer: the opening is found from the drawer's front and the walls seen."""

import numpy as np
import pytest

from agent.skill_choice import SkillChoice, build_registry
from skills.base import RoutedSkill
from skills.heuristic.drawer_place import DrawerPlaceConfig, drawer_opening
from skills.heuristic.place_in import PlaceInSkill


def _open_drawer(pulled: float) -> np.ndarray:
    """What the head sees of a drawer pulled ``pulled`` m out of a chest whose front is the plane
    x = 0.54 (normal +x): its front (y 1.1-1.57, z 0.43-0.755) and its side walls' upper parts."""
    rng = np.random.default_rng(0)
    front = np.column_stack([np.full(3000, 0.54 + pulled) + rng.normal(0, 0.002, 3000),
                             rng.uniform(1.1, 1.57, 3000), rng.uniform(0.43, 0.755, 3000)])
    walls = [np.column_stack([rng.uniform(0.54, 0.54 + pulled, 800), np.full(800, y), rng.uniform(0.6, 0.68, 800)])
             for y in (1.11, 1.56)]
    return np.concatenate([front, *walls])


def test_the_object_is_let_go_over_the_middle_of_the_opening_above_the_rim():
    opening = drawer_opening(_open_drawer(0.25), (0.54, 1.335), (1.0, 0.0))
    # Along the normal: from 4 cm past the chest's front to 4 cm inside the front's 3 cm band:
    # 0.04 .. 0.25 - 0.03 - 0.04 = 0.18, middle 0.11 out; across: the front's middle.
    assert opening.middle == pytest.approx([0.54 + 0.11, 1.335], abs=0.01)
    assert opening.length == pytest.approx(0.14, abs=0.01)
    assert opening.rim == pytest.approx(0.755, abs=0.005)


def test_a_drawer_open_a_few_centimetres_has_no_opening_to_drop_into():
    with pytest.raises(ValueError, match="open only 10 cm"):
        drawer_opening(_open_drawer(0.10), (0.54, 1.335), (1.0, 0.0))
    with pytest.raises(ValueError, match="open only 17 cm"):
        drawer_opening(_open_drawer(0.17), (0.54, 1.335), (1.0, 0.0))
    # 20 cm out: the centre may go 0.04 .. 0.20 - 0.03 - 0.04 = 0.13, a 9 cm stretch.
    assert drawer_opening(_open_drawer(0.20), (0.54, 1.335), (1.0, 0.0)).length == pytest.approx(0.09, abs=0.01)
    with pytest.raises(ValueError, match="must be positive"):
        DrawerPlaceConfig(min_opening=0.0)


def test_place_in_a_drawer_defaults_to_the_heuristic_skill_and_the_learned_one_can_be_chosen():
    calls = SkillChoice().resolved_calls()
    assert calls[("place_in", "top drawer")] == calls[("place_in", "bottom drawer")] == "heuristic"
    assert SkillChoice({"place_in(top drawer)": "slap"}).resolved_calls()[("place_in", "top drawer")] == "slap"
    placer = build_registry(SkillChoice(learned=False)).get("place_in")
    assert isinstance(placer, RoutedSkill) and isinstance(placer.skill_for("bottom drawer"), PlaceInSkill)
