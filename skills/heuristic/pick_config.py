"""The settings of a pick: the grasp geometry, the lift, what counts as held, how close to contact
the final move may stop, and where else the base may try from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from skills.heuristic.grasp_geometry import GraspConfig
from skills.navigation import NavigationConfig


@dataclass(frozen=True)
class PickConfig:
    """grasp: grasp geometry; lift: how far (m) to raise after closing; held_width: least finger gap
    (m) that means something is held; obstacle_voxel: resolution (m) of the collision cloud;
    contact_tolerance: how far (m) short of the grasp the final move may stop on contact and still
    close; side_contact_tolerance: the same along the arm for a side grasp (the pads straddle a
    bottle's axis while they are less than its radius short).
    A failed grasp backs the gripper off (open, out along the approach, stowed) before it reports,
    so that a retry, or the next skill, starts from a safe pose. other_sides: when every grasp
    from where the base stands is blocked or out of reach, how many standoffs on other sides of
    the object are driven to and tried (0: none), each turned at least ``other_side_turn`` (rad)
    from the sides tried before; navigation: how the base drives there; bottom_from_support:
    take the surface seen around the object as its bottom where the object's lower part went
    unseen (`grasping.object_bottom`; not in a person's hand, which is no flat support).
    The approach keeps clear of everything seen, the object included; only the final move onto
    the grasp (straight down, or straight along the arm) goes unchecked."""

    grasp: GraspConfig = GraspConfig()
    lift: float = 0.15
    held_width: float = 0.004
    obstacle_voxel: float = 0.02
    contact_tolerance: float = 0.015
    side_contact_tolerance: float = 0.025
    other_sides: int = 2
    other_side_turn: float = math.radians(60.0)
    navigation: NavigationConfig = NavigationConfig()
    bottom_from_support: bool = True

    def __post_init__(self) -> None:
        if self.lift <= 0 or self.held_width < 0:
            raise ValueError("lift must be > 0 and held_width >= 0")
