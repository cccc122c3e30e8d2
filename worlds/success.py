"""Success checks: each a function of the ground truth, its condition in its docstring.

A skill or task succeeds only when one of these says so after physics has
settled (docs/DESIGN.md). They read the simulator through `GroundTruth` and nothing
else, so they can be checked in constructed states.
"""

from __future__ import annotations

from worlds.ground_truth import GroundTruth

FULLY_OPEN = 0.95
CLOSED = 0.10
WIPED = 0.7


def object_on_surface(truth: GroundTruth, obj: str, target: str) -> bool:
    """True when ``obj`` rests on a surface of ``target`` (a furniture name, surface name or category).

    Condition: the object is at rest, touches one of that surface's geoms, and its
    centre of mass lies above the surface's top and over its usable rectangle
    (in the furniture's frame).
    """
    surfaces = truth.surfaces(target)
    if not surfaces:
        raise KeyError(f"no surface called {target!r}")
    if not truth.at_rest(obj):
        return False
    touching = truth.geoms_touching(truth.object(obj).body)
    com = truth.object_com(obj)
    for s in surfaces:
        if not touching & truth.index.geom_ids(s.geoms):
            continue
        local = truth.surface_local(com, s)
        if local[2] > s.z - 0.005 and s.rect.expanded(0.02).contains(local[0], local[1]):
            return True
    return False


def object_inside(truth: GroundTruth, obj: str, receptacle: str) -> bool:
    """True when ``obj`` is inside ``receptacle`` (a drawer, cabinet, fridge, sink, bowl or basket).

    Condition: the object is at rest and its centre of mass lies within the
    receptacle's inner box, taken in the receptacle's own (possibly moving) frame.
    """
    volume = truth.volume(receptacle)
    return truth.at_rest(obj) and truth.in_volume(truth.object_com(obj), volume)


def articulation_open(truth: GroundTruth, articulation: str, fraction: float = 0.5) -> bool:
    """True when a drawer or door is open at least ``fraction`` of its travel.

    ``fraction=1.0`` means fully open, taken as >= 95% of the travel (the joint
    limit is soft, so exactly 100% is never measured).
    """
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    return truth.open_fraction(articulation) >= min(fraction, FULLY_OPEN)


def articulation_closed(truth: GroundTruth, articulation: str, tolerance: float = CLOSED) -> bool:
    """True when a drawer or door is closed to within ``tolerance`` (10%) of its travel."""
    return truth.open_fraction(articulation) <= tolerance


def object_held(truth: GroundTruth, obj: str) -> bool:
    """True when the robot holds ``obj``: both fingers touch it, and it is lifted off every support.

    Lifted means: ``obj`` and whatever rests on or in it (candies in a cup, a lemon in a
    basket: the movable objects connected to it through contacts) touch nothing but the robot
    and each other.
    """
    touching = truth.geoms_touching(truth.object(obj).body)
    left, right = truth.index.finger_geoms
    if not (touching & left and touching & right):
        return False
    robot = truth.index.robot_geom
    geom_body = truth.model.geom_bodyid
    object_bodies = {truth.index.body_id[o.body] for o in truth.index.objects.values()}
    carried = {truth.index.body_id[truth.object(obj).body]}
    frontier = list(carried)
    contacts = truth.contacts()
    while frontier:
        body = frontier.pop()
        for c in contacts:
            b1, b2 = geom_body[c.geom1], geom_body[c.geom2]
            for mine, other, other_geom in ((b1, b2, c.geom2), (b2, b1, c.geom1)):
                if mine != body or other in carried or robot[other_geom]:
                    continue
                if other not in object_bodies:
                    return False
                carried.add(other)
                frontier.append(other)
    return True


def candies_in(truth: GroundTruth, container: str, fraction: float = 0.5) -> bool:
    """True when at least ``fraction`` (50%) of the candies lie inside ``container`` (e.g. the bowl).

    Each candy counts when its centre is inside the container's inner box; candies need not
    be at rest (a poured pile settles slowly).
    """
    volume = truth.volume(container)
    candies = truth.object_names(role="candy")
    if not candies:
        raise KeyError("this apartment has no candies")
    inside = sum(truth.in_volume(truth.object_com(c), volume) for c in candies)
    return inside >= fraction * len(candies)


def object_in_hand(truth: GroundTruth, obj: str) -> bool:
    """True when ``obj`` rests in the person's open hand and the robot has let go.

    Condition: at rest, touching the hand's geoms, touching no robot geom.
    """
    touching = truth.geoms_touching(truth.object(obj).body)
    robot = truth.index.robot_geom
    return (truth.at_rest(obj) and bool(touching & truth.index.person_geoms)
            and not any(robot[g] for g in touching))


def surface_wiped(truth: GroundTruth, target: str, fraction: float = WIPED) -> bool:
    """True when a stain on ``target`` (a furniture name, surface name or category) is wiped.

    Condition: at least ``fraction`` of one of its stains' tiles were passed over by a wipe tool
    pressed on the surface (`worlds.wiping`); the issue's threshold is 70%.
    """
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    stains = truth.stains_on(target)
    if not stains:
        raise KeyError(f"no stain on {target!r}; stained: {', '.join(truth.index.stains) or 'nothing'}")
    return any(truth.wiped_fraction(s.name) >= fraction for s in stains)


def robot_collided_with_furniture(truth: GroundTruth, min_force: float = 1.0) -> bool:
    """True when any robot geom presses on static furniture or a wall with more than ``min_force`` N.

    Drawers and doors are excluded: the robot touches them on purpose to open and close them.
    """
    return bool(truth.robot_furniture_contacts(min_force))
