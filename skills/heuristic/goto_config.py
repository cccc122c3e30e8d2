"""goto's settings: the search, the standoff search, and what it does before a receptacle's front
and the person's hand."""

from __future__ import annotations

from dataclasses import dataclass

from perception.scan import HeadScanConfig
from skills.heuristic.finding import FARTHER_LOOKS, HIDDEN_TOLERANCE
from skills.heuristic.fronts import FrontConfig
from skills.heuristic.handover import HandOverConfig
from skills.heuristic.inspection import InspectionConfig
from skills.motion.standoff import StandoffConfig, StandoffSearchConfig
from skills.navigation import NavigationConfig


@dataclass(frozen=True)
class GotoConfig:
    """max_frontiers: frontiers visited before giving up; confirm_radius: how near (m) a close look
    must see X to its mapped position to confirm it; confirm_looks: how many close looks must
    see it, of at most two more (with the default noise a false detection on the same object
    twice is rarer than 1 in 400; the detector's 10% misses leave a real object seen fewer than
    two times in four about 1 in 270 times); retry_after: frontiers explored before an instance
    whose approach failed is tried again; standoff: the fixed-distance standoff
    settings of `choose_standoff` (kept for callers; goto itself uses ``search``);
    min_frontier_distance: frontiers closer than this (m) are not worth a drive; search: the
    reach-aware standoff search; standoff_tries: how many of its best candidates are tried in
    turn when the drive to one cannot be planned; inspection: the look at furniture tops seen only
    from afar once no frontier is left (`skills.heuristic.inspection`); open_door_shifts: how far
    (m) along the front, away from the hinge, the return to a door the agent opened may stand
    when the swung door covers every pose straight before the front's centre (those that keep
    the arm's line 10 cm inside the opening); inside_depth: how far (m) behind an opened door's
    front the return to it takes the receptacle to be (where the next skill looks)."""

    max_frontiers: int = 12
    confirm_radius: float = 0.35
    confirm_looks: int = 2
    retry_after: int = 3
    standoff: StandoffConfig = StandoffConfig()
    search: StandoffSearchConfig = StandoffSearchConfig()
    standoff_tries: int = 3
    navigation: NavigationConfig = NavigationConfig()
    min_frontier_distance: float = 0.8
    front_targets: tuple[str, ...] = ("fridge", "cabinet", "drawer", "chest of drawers")
    front_distances: tuple[float, ...] = (0.8, 0.7, 0.9, 1.0, 0.6)
    front_looks: int = 2
    open_door_shifts: tuple[float, ...] = (0.1, 0.2)
    inside_depth: float = 0.25
    tuck_held: bool = True
    farther_looks: tuple[float, ...] = FARTHER_LOOKS
    hidden_tolerance: float = HIDDEN_TOLERANCE
    front: FrontConfig = FrontConfig()
    scan: HeadScanConfig = HeadScanConfig()
    person_target: str = "human"
    hand_looks: int = 3
    hand_look_distance: float = 1.1
    hand: HandOverConfig = HandOverConfig()
    inspection: InspectionConfig = InspectionConfig()

    def __post_init__(self) -> None:
        if self.max_frontiers < 0:
            raise ValueError("max_frontiers must be >= 0")
        if not 1 <= self.confirm_looks <= 2:
            raise ValueError(f"confirm_looks must be 1 or 2, got {self.confirm_looks}")
