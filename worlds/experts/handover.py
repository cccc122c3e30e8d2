"""Hand the held object over to the person: into the palm of the hand held out, palm up.

The person's hand is a small cupped surface at about table height (`worlds.apartment.furniture.
build_person`); handing over is placing onto it from above, past the rims of fingers and thumb.
The robot stands in front of the hand or beside it, away from the body, the arm reaching over it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worlds import success as S
from worlds.experts.base import ExpertPlan, set_object
from worlds.experts.place import front_pose, hanging_drop, held_reaches
from worlds.geometry import to_base
from worlds.reach import keyframes
from worlds.world import World

PERSON = "human"
HELD = "lemon"
# Height (m) of the held object's bottom over the palm at the first keyframe (the rims stand 2 cm)
# and at release.
ABOVE_PALM = 0.035
RELEASE_ABOVE_PALM = 0.012


def person_hand(world: World):
    """The person's furniture entry and the hand's surface."""
    person = next(f for f in world.apartment.furniture if f.category == PERSON)
    return person, world.ground_truth().surfaces(f"{person.name}/hand")[0]


@dataclass(frozen=True)
class HandOver:
    """Put the held object (the lemon) into the person's open hand.

    Task: carry the object (held from above) over the palm, its bottom 3.5 cm above it, lower it
    to 1.2 cm above the palm, open the fingers, lift the open gripper 12 cm.
    Keyframes (4): above (closed), release height (closed), open, raised (open).
    Randomization: the spot on the palm (+-1.5 cm about its middle), the standoff (before the
    fingers or on the hand's outer side, arm extension 0.30-0.46 m, heading +-3 deg).
    Set-up: an object already in the hand is moved to where the lemon stood before the set-up
    grasp took it.
    Success: `object_in_hand` (at rest on the hand, the robot not touching it), after physics
    settles.
    """

    verb: str = "hand_over"
    skill: str = "hand_over"
    target: str = PERSON
    holds: str | None = HELD
    instructions: tuple[str, ...] = ("hand the lemon over to the person", "give the lemon to the person",
                                     "put it into the person's hand")

    def setup(self, world: World, rng: np.random.Generator) -> dict:
        person, hand = person_hand(world)
        pose = world.ground_truth().body_pose(hand.body)
        cx, cy = hand.rect.center
        spot = pose[:3, :3] @ np.array([cx, cy, hand.z]) + pose[:3, 3]
        spot[:2] += rng.uniform(-0.015, 0.015, 2)
        # Before the fingers (the person's forward axis) or on the hand's outer side (its -y).
        sides = [pose[:2, 0], -pose[:2, 1]]
        for _ in range(40):
            normal = sides[int(rng.integers(len(sides)))]
            try:
                base = front_pose(world, spot, normal, float(rng.uniform(0.30, 0.46)), rng)
            except RuntimeError:
                continue
            world.place_robot(*base)
            truth = world.ground_truth()
            held_by_person = [o for o in truth.object_names() if o != HELD and _on_hand(world, o, spot)]
            return {"spot": spot.tolist(), "standoff": list(base), "person": person.name,
                    "lemon_home": world.ground_truth().object_pose(HELD)[:3, 3].tolist(),
                    "in_hand": held_by_person}
        raise RuntimeError("no room for the robot before the person's hand")

    def after_grasp(self, world: World, rng: np.random.Generator, setup: dict) -> None:
        home = np.asarray(setup["lemon_home"])
        for name in setup["in_hand"]:
            set_object(world, name, (home[0], home[1], home[2] + 0.003), float(rng.uniform(-math.pi, math.pi)))
        world.step(duration=0.3)

    def plan(self, world: World, rng: np.random.Generator, setup: dict) -> ExpertPlan:
        base = world.proprioception().base_pose
        spot = np.asarray(setup["spot"])
        drop = hanging_drop(world, HELD)
        up = np.array([0.0, 0.0, 1.0])
        release = spot + (drop + RELEASE_ABOVE_PALM) * up
        above = spot + (drop + ABOVE_PALM) * up
        a, b, c = held_reaches(world, to_base(np.array([above, release, release + 0.12 * up]), base))
        positions, quats, grip = keyframes([(a, True), (b, True), (b, False), (c, False)])
        return ExpertPlan(to_base(spot, base), positions, quats, grip, {"drop": drop})

    def success(self, world: World) -> bool:
        return S.object_in_hand(world.ground_truth(), HELD)


def _on_hand(world: World, name: str, spot: np.ndarray) -> bool:
    """Whether object ``name`` lies on the hand: within 8 cm of its middle, at most 5 cm above.
    Geometric, not `success.object_in_hand`: the set-up looks before physics has run, when no
    contact is known yet and nothing is at rest."""
    p = world.ground_truth().object_position(name)
    return bool(np.linalg.norm(p[:2] - spot[:2]) < 0.08 and -0.02 < p[2] - spot[2] < 0.05)
