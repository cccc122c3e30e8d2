"""Top-down grasps from a detector mask and depth, as the SLAP paper's heuristic pick does.

The object's points (its mask, deprojected) give its centre, top and extent.
The gripper comes straight down over the centre, fingers closing across the
object's narrow side (the minor axis of its footprint). Objects wider than the
open gripper are taken by the rim nearest the robot, fingers across the wall.

The camera sees only an object's near side, so the mean of its points lies
toward the camera, and inside a bowl the far wall dominates. Round objects'
centres are therefore taken from their silhouette: the lateral extent (across
the line of sight) gives the diameter and the lateral centre, the nearest point
plus half the diameter the depth.

Tall objects (a bottle) and objects too high for a downward gripper are taken
from the side instead (`plan_side`): the gripper level, pointing along the arm,
fingers closing horizontally around the object's lower part.

Objects beyond a downward gripper's reach that are too short for a level one (an
apple or a sponge at the back of a kitchen counter) are taken with the gripper
tilted down (`plan_tilted`): pointing outward and below level, the wrist and the
gripper's housing stand above the fingertips, so the pads can close low on a
short object, and the grasp centre reaches about 0.2 m farther out than pointing
straight down.

This module is the geometry: where the grasp centre goes and how the fingers close, from the
points alone. How the arm reaches a planned grasp (its IK targets) and how far the fingers open
is `skills.heuristic.grasp_kinematics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

# Detector masks fall about this many pixels short of a round object's lateral edges (1-2 px of
# erosion, plus the grazing edge pixels), measured on the apple and the bottle.
MASK_SHORTFALL_PX = 3.0
# What a rim grasp's fingers close across (m): the wall, with room for the estimate's error.
RIM_WIDTH = 0.04
# How far (m) below the lowest point seen a round object's bottom may be taken to lie.
HIDDEN_BOTTOM_MAX = 0.05
# The detector's eroded mask can lose a flat object's side faces (a 3.8 cm sponge lying on a
# table, seen from 0.8 m, kept only its top centimetre: the pads closed above it). Where the
# surface around an object lies at least this far (m) below its lowest point seen, and at most
# `HIDDEN_BOTTOM_MAX`, that surface is taken as its bottom; nearer, the points seen are.
HIDDEN_SIDES_MIN = 0.015


def surface_under(points: np.ndarray, scene: np.ndarray, radius: float = 0.12, gap: float = 0.03,
                  layer: float = 0.005) -> float | None:
    """The height (m) of the flat surface an object seen as ``points`` stands on: the densest
    ``layer``-thick slice of the ``scene``'s points within ``radius`` of its centre but at least
    ``gap`` from each of its points (the mask's eroded edge leaves the object's own rim among
    the scene's), from `HIDDEN_BOTTOM_MAX` below its lowest point seen to ``layer`` above it. A
    table around the object fills one slice; a neighbour's side spreads over many. None with
    fewer than 10 such points."""
    if not len(points) or not len(scene):
        return None
    lowest = float(np.percentile(points[:, 2], 1))
    centre = np.median(points[:, :2], axis=0)
    band = scene[(np.linalg.norm(scene[:, :2] - centre, axis=1) < radius)
                 & (scene[:, 2] > lowest - HIDDEN_BOTTOM_MAX) & (scene[:, 2] < lowest + layer)]
    if len(band):
        apart, _ = cKDTree(points[:, :2]).query(band[:, :2])
        band = band[apart >= gap]
    if len(band) < 10:
        return None
    slices = np.floor((band[:, 2] - band[:, 2].min()) / layer).astype(int)
    densest = np.bincount(slices).argmax()
    return float(np.median(band[slices == densest, 2]))


def object_bottom(points: np.ndarray, support: float | None = None) -> float:
    """An object's bottom height (m): its lowest points seen (the 1st percentile), or the
    ``support`` it stands on (`HIDDEN_SIDES_MIN`) where the lower part was not seen."""
    bottom = float(np.percentile(points[:, 2], 1))
    if support is not None and bottom - HIDDEN_BOTTOM_MAX <= support <= bottom - HIDDEN_SIDES_MIN:
        return float(support)
    return bottom


# A level gripper's housing reaches 4.7 cm below its grasp centre (measured on the model).
SIDE_MIN_HEIGHT = 0.055
# link_grasp_center sits 13 mm beyond the fingertip pads' centres along the gripper's axis.
GRASP_CENTER_BEYOND_PADS = 0.013
# Tilted down by 0.4-1.0 rad, the gripper's lowest parts are its fingertips (the housing rises
# above the grasp centre): their collision boxes reach 1.2-2.2 cm below the grasp centre, the
# most half open (measured in the simulator, tilt 0.7). The grasp centre keeps this much (m)
# above the support, so that the fingers open and close clear of it.
TILT_MIN_HEIGHT = 0.025


@dataclass(frozen=True)
class GraspConfig:
    """max_width: widest object (m) the open fingers take whole; pinch_depth: how far below the
    top (m) the pads close; min_height: least height (m) of the pads above the support;
    approach_height: how far (m) above the grasp the gripper waits before the final move.
    Side grasps: side_height: height (m) above the object's bottom where the fingers close (at
    most 3 cm below its top, at least ``SIDE_MIN_HEIGHT`` so the gripper clears the support);
    side_first_height: objects at least this tall (m) are taken from the side first;
    side_min_object_height: shortest object (m, as its points show it) taken from the side;
    side_max_width: widest object (m) taken from the side; side_depth: how far (m) past the
    object's axis the grasp centre goes. The model's grasp centre lies 1.5 cm beyond the
    fingertip frames, so a grasp centred on the axis closes the pads on the near half of a
    round object, and their squeeze then pushes it out of the hand: it slipped out on the way
    while the gap shrank. Past the axis, the pads close on its widest part or just beyond it."""

    max_width: float = 0.13
    pinch_depth: float = 0.03
    min_height: float = 0.022
    approach_height: float = 0.12
    side_height: float = 0.08
    side_first_height: float = 0.16
    side_min_object_height: float = SIDE_MIN_HEIGHT + 0.025
    side_max_width: float = 0.1
    side_depth: float = 0.02
    tilt: float = 0.7
    tilted: bool = True

    def __post_init__(self) -> None:
        if self.max_width <= 0 or self.pinch_depth <= 0 or self.approach_height <= 0:
            raise ValueError("grasp sizes must be positive")
        if (self.side_height <= 0 or self.side_first_height <= 0 or self.side_max_width <= 0
                or self.side_min_object_height < SIDE_MIN_HEIGHT):
            raise ValueError("side-grasp sizes must be positive, and the shortest object taken from the side "
                             f"at least SIDE_MIN_HEIGHT ({SIDE_MIN_HEIGHT} m) tall")
        if self.side_depth < 0:
            raise ValueError("side_depth must be >= 0")
        if not 0.4 <= self.tilt <= 1.2:
            raise ValueError(f"tilt must be within [0.4, 1.2] rad (the housing clears the support from 0.4 on; "
                             f"the wrist pitches down to 1.57), got {self.tilt}")


@dataclass(frozen=True)
class GraspPlan:
    """Where the grasp centre goes (odometry frame), the horizontal closing direction of the
    fingers, the object's top and bottom heights, whether it is a rim grasp, and whether the
    gripper comes from the side (pointing along ``-closing`` turned by 90 degrees, level), and the
    object's width (m) across the fingers where they close (0 if unknown; a rim grasp: the wall),
    for a side grasp how far (m) past the object's axis its centre lies, how far (rad) below
    level the gripper points (0: level; `plan_tilted`) and, where the object's shape decides it
    (an elongated object taken tilted), the horizontal direction it must point (else None);
    turn_to: a closing direction the open fingers turn to, in place around the object, before
    they close (`across_arm`), and reach_radius: how far (m) the object reaches from the grasp
    centre, which the open fingers must clear to turn."""

    position: np.ndarray
    closing: np.ndarray
    top: float
    bottom: float
    rim: bool
    side: bool = False
    width: float = 0.0
    depth: float = 0.0
    tilt: float = 0.0
    pointing: np.ndarray | None = None
    turn_to: np.ndarray | None = None
    reach_radius: float = 0.0


# Footprints whose principal axes (standard deviations) are within this factor of each other are
# round (a fruit seen from one side shows a crescent of up to about 1.5).
ROUND_AXES = 1.5
# A flat top: at least this share of an object's points within this height (m) of its top. Such
# an object is a box or a can, never treated as round: a sponge (10 x 6.6 cm, seen from the side
# within the round factor) was pinched along its length, nearly at the fingers' widest, and
# shaken loose by the first turn; an apple has about a fifth of its points so near its top, a
# sponge more than half.
FLAT_TOP_BAND = 0.004
FLAT_TOP_SHARE = 0.4
# Points spanning less height (m) than this show no top face apart from the rest: a lemon's
# eroded mask at 1 m left its top 1.1 cm, half of it within the band, and the lemon, taken for
# a 1.2 cm box with its bottom there, was pinched above its top.
FLAT_TOP_MIN_SPAN = 0.015


def flat_topped(points: np.ndarray, top: float) -> bool:
    """Whether an object's points (N x 3) show a flat top at height ``top`` (`FLAT_TOP_SHARE`),
    over more than `FLAT_TOP_MIN_SPAN` of height."""
    if top - float(np.percentile(points[:, 2], 1)) < FLAT_TOP_MIN_SPAN:
        return False
    return bool(np.mean(points[:, 2] > top - FLAT_TOP_BAND) >= FLAT_TOP_SHARE)


def is_round(xy: np.ndarray) -> bool:
    """Whether a footprint's principal axes are within a factor ``ROUND_AXES`` of each other."""
    if len(xy) < 3:
        return True
    evals = np.linalg.eigvalsh(np.cov((xy - xy.mean(axis=0)).T))
    return bool(evals[1] < ROUND_AXES ** 2 * max(evals[0], 1e-12))


# Points this close (m) below an object's top are its top face.
TOP_FACE_BAND = 0.012


def face_centre(points: np.ndarray, top: float, minor: np.ndarray, major: np.ndarray, fallback: np.ndarray
                ) -> np.ndarray:
    """The middle of an elongated object's top face: the midpoint of its extent along both axes.
    The median of the upper points is not: the near side face shows up in them and the nearer
    part of the top is seen more densely, which put a sponge's grasp 2 cm toward the robot and
    its far finger on the sponge's top. ``fallback`` when the top face shows too few points."""
    face = points[points[:, 2] > top - TOP_FACE_BAND][:, :2]
    if len(face) < 10:
        return fallback
    middle = np.median(face, axis=0)
    along_minor = np.percentile((face - middle) @ minor, [3, 97]).mean()
    along_major = np.percentile((face - middle) @ major, [3, 97]).mean()
    return middle + along_minor * minor + along_major * major


# How far (m) below a round object's widest part its pads close.
BELOW_MIDDLE = 0.005
# The pads' footprint beside an object taken from above: how far (m) beyond its width a pad
# reaches, and half its width across the closing direction.
PAD_REACH = 0.03
PAD_HALF_WIDTH = 0.012


def under_pads(points: np.ndarray, centre: np.ndarray, width: float, pinch: float, closing: np.ndarray) -> int:
    """How many object points stand where the pads come down around ``centre`` closing along
    ``closing`` on an object ``width`` wide: beyond its width but within `PAD_REACH` of it,
    within `PAD_HALF_WIDTH` of the closing line, above the pinch height. A mug's handle there
    holds a pad up (the fingers closed beside the mug)."""
    d = points[:, :2] - centre
    along = np.abs(d @ closing)
    across = np.abs(d @ np.array([-closing[1], closing[0]]))
    edge = width / 2
    return int(np.sum((along > edge + 0.005) & (along < edge + PAD_REACH) & (across < PAD_HALF_WIDTH)
                      & (points[:, 2] > pinch)))


def silhouette_centre(xy: np.ndarray, viewpoint: np.ndarray, pad: float = 0.0) -> tuple[np.ndarray, float]:
    """Centre (x, y) and diameter of a round object seen from ``viewpoint`` (x, y): the lateral
    extent across the line of sight is unbiased by which side is visible; the depth is the nearest
    point's plus half that diameter (at least the points' median). ``pad`` (m) widens the
    silhouette on both sides: masks fall short of the object's border where the line of sight
    grazes it (the lateral edges; the nearest point, seen face on, is not affected)."""
    middle = np.median(xy, axis=0)
    u = middle - np.asarray(viewpoint, dtype=float)[:2]
    n = np.linalg.norm(u)
    if n < 1e-6:
        return middle, float(np.ptp(xy[:, 0]))
    u /= n
    w = np.array([-u[1], u[0]])
    lat = xy @ w
    dep = xy @ u
    lo, hi = np.percentile(lat, [1, 99])
    diameter = float(hi - lo) + 2 * pad
    front = float(np.percentile(dep, 1))
    depth = max(front + diameter / 2, float(np.median(dep)))
    return depth * u + 0.5 * (lo + hi) * w, diameter


def point_spacing(points: np.ndarray) -> float:
    """Median distance (m) between neighbouring points: about one pixel's footprint."""
    if len(points) < 2:
        return 0.0
    dist, _ = cKDTree(points).query(points, k=2)
    return float(np.median(dist[:, 1]))


def upper_xy(points: np.ndarray, bottom: float, top: float) -> np.ndarray:
    """The footprint (x, y) of an object's upper 70% (all its points when too few are there):
    what the fingers close around, without the support's edge under it."""
    upper = points[points[:, 2] > bottom + 0.3 * (top - bottom)]
    return (upper if len(upper) >= 10 else points)[:, :2]


def plan_top_down(points: np.ndarray, robot_xy: np.ndarray, config: GraspConfig | None = None,
                  round_closing: np.ndarray | None = None, support: float | None = None) -> GraspPlan:
    """A top-down grasp for an object seen as ``points`` (N x 3, odometry frame), standing on
    ``support`` (the height of the surface seen around it, if known: `object_bottom`).

    Elongated objects are pinched across their narrow side at the middle of their top face
    (`face_centre`); round ones (footprint axes within a factor ``ROUND_AXES``, and no flat top:
    `flat_topped`) along ``round_closing`` when given (the base's heading, so the open fingers
    can also slide in sideways, across the arm), around their silhouette centre as seen from
    ``robot_xy`` (the camera stands above the base). Where part of the object stands under a pad
    (`under_pads`: a mug's handle), the fingers close a quarter turn away if less stands there.
    """
    config = config or GraspConfig()
    if len(points) < 10:
        raise ValueError(f"too few object points ({len(points)}) to plan a grasp")
    top = float(np.percentile(points[:, 2], 97))
    bottom = object_bottom(points, support)
    xy = upper_xy(points, bottom, top)
    centre = np.median(xy, axis=0)
    cov = np.cov((xy - centre).T) if len(xy) > 2 else np.eye(2)
    evals, evecs = np.linalg.eigh(cov)
    minor = evecs[:, 0]
    diameter = 0.0
    # Roundness from all the points: the upper ones alone (a bowl's rim and far inner wall) can
    # form a crescent.
    roundish = evals[1] < ROUND_AXES ** 2 * max(evals[0], 1e-12) or is_round(points[:, :2])
    if round_closing is not None and roundish and not flat_topped(points, top):
        minor = np.asarray(round_closing, dtype=float) / np.linalg.norm(round_closing)
        centre, diameter = silhouette_centre(points[:, :2], robot_xy, MASK_SHORTFALL_PX * point_spacing(points))
        if diameter <= config.max_width:
            # A ball's lower half is hidden from the head camera: its bottom is a diameter below its top.
            bottom = min(bottom, max(top - diameter, bottom - HIDDEN_BOTTOM_MAX))
    else:
        centre = face_centre(points, top, minor, evecs[:, 1], centre)

    def width_along(closing: np.ndarray) -> float:
        extent = np.percentile((xy - centre) @ closing, [3, 97])
        return max(float(extent[1] - extent[0]), diameter)

    width = width_along(minor)
    # A round object's pads close just below its widest part: above it, their squeeze pushes it
    # down out of the fingers (an apple pinched 5 mm above its middle slid until the pads' gap had
    # closed by 1.7 cm over a 200 s drive; pinched 5 mm below it, by 1.2 cm).
    depth = max(config.pinch_depth, diameter / 2 + BELOW_MIDDLE) if diameter else config.pinch_depth
    pinch = max(bottom + config.min_height, top - depth)
    blocked = under_pads(points, centre, width, pinch, minor)
    if blocked:
        turned = np.array([-minor[1], minor[0]])
        turned_width = width_along(turned)
        if turned_width <= config.max_width and under_pads(points, centre, turned_width, pinch, turned) < blocked:
            minor, width = turned, turned_width
    if width <= config.max_width:
        return GraspPlan(np.array([*centre, pinch - GRASP_CENTER_BEYOND_PADS]), minor, top, bottom, False,
                         width=width)
    toward = np.asarray(robot_xy) - centre
    toward /= max(np.linalg.norm(toward), 1e-9)
    radial = (xy - centre) @ toward
    rim_distance = float(np.percentile(radial, 97)) - 0.012
    if diameter:
        rim_distance = max(rim_distance, diameter / 2 - 0.012)
    rim = centre + rim_distance * toward
    rim_pinch = top - 0.02
    return GraspPlan(np.array([*rim, rim_pinch - GRASP_CENTER_BEYOND_PADS]), toward, top, bottom, True,
                     width=RIM_WIDTH)


def across_arm(plan: GraspPlan, points: np.ndarray, heading: np.ndarray, config: GraspConfig | None = None
               ) -> GraspPlan | None:
    """``plan`` (top-down, not a rim grasp) with the fingers closing along the base's ``heading``,
    across the arm, or None when the object is wider than ``max_width`` that way. Where the lift
    has no room above the grasp the gripper slides in along the arm at grasp height
    (`pre_grasp`); only fingers closing across the arm straddle the object on the way, one
    closing along the arm pushes it ahead (traced: a sponge on a 0.92 m counter slid 8 cm off
    its grasp, twice). Closed across the sponge's length, the pads held it by two corners
    (finger gap 12 cm) and it slipped out on the drive that followed: the fingers first turn,
    around it, back to ``plan``'s closing (``turn_to``) where they clear it (``reach_radius``)."""
    config = config or GraspConfig()
    if plan.side or plan.rim:
        return None
    closing = np.asarray(heading, dtype=float) / np.linalg.norm(heading)
    xy = upper_xy(points, plan.bottom, plan.top)
    extent = np.percentile((xy - plan.position[:2]) @ closing, [3, 97])
    width = 2 * float(np.max(np.abs(extent)))
    if width > config.max_width:
        return None
    radius = float(np.percentile(np.linalg.norm(xy - plan.position[:2], axis=1), 97))
    return replace(plan, closing=closing, width=width, turn_to=plan.closing, reach_radius=radius)


def plan_side(points: np.ndarray, robot_xy: np.ndarray, config: GraspConfig | None = None) -> GraspPlan:
    """A side grasp for an object seen as ``points`` (N x 3): the grasp centre ``side_depth`` past
    the object's vertical axis (its silhouette centre seen from ``robot_xy``), ``side_height`` above
    its bottom (see `GraspConfig`); the fingers close horizontally across the line from the robot.
    Raises ValueError when the object is too wide or too short for it."""
    config = config or GraspConfig()
    if len(points) < 10:
        raise ValueError(f"too few object points ({len(points)}) to plan a grasp")
    top = float(np.percentile(points[:, 2], 97))
    bottom = float(np.percentile(points[:, 2], 1))
    if top - bottom < config.side_min_object_height:
        raise ValueError(f"object {(top - bottom) * 100:.0f} cm tall: too short for a side grasp")
    height = max(min(config.side_height, top - bottom - 0.03), SIDE_MIN_HEIGHT)
    z = bottom + height
    # The silhouette of the part the fingers close on (its lower half, below a bottle's neck).
    band = points[(points[:, 2] > bottom + 0.2 * height) & (points[:, 2] < bottom + 2.0 * height)]
    band = band if len(band) >= 10 else points
    centre, diameter = silhouette_centre(band[:, :2], robot_xy, MASK_SHORTFALL_PX * point_spacing(points))
    if diameter > config.side_max_width:
        raise ValueError(f"object {diameter * 100:.0f} cm wide: too wide for a side grasp")
    toward = centre - np.asarray(robot_xy, dtype=float)[:2]
    toward /= max(np.linalg.norm(toward), 1e-9)
    closing = np.array([-toward[1], toward[0]])
    position = np.array([*(centre + config.side_depth * toward), z])
    return GraspPlan(position, closing, top, bottom, False, side=True, width=diameter, depth=config.side_depth)


def plan_tilted(points: np.ndarray, robot_xy: np.ndarray, config: GraspConfig | None = None) -> GraspPlan:
    """A tilted side grasp for an object seen as ``points`` (N x 3): the gripper pointing away from
    ``robot_xy``, ``config.tilt`` below level, fingers closing horizontally; the pads at the
    object's middle height (a ball's hidden lower half counted, as for a top-down grasp), the
    grasp centre at least `TILT_MIN_HEIGHT` above its bottom and ``side_depth`` past its middle.
    An object without a flat top (`flat_topped`: a fruit, a cup) is taken across the line from
    the robot as a round one (any pointing the wrist allows); a flat-topped one (a sponge, a box)
    across its narrow side, the gripper pointing along its length
    (``pointing``) where that lies within `TILT_MAX_TURN` of the line, else across the line.
    Raises ValueError when the object is wider than `TILT_MAX_WIDTH` where the fingers close."""
    config = config or GraspConfig()
    if len(points) < 10:
        raise ValueError(f"too few object points ({len(points)}) to plan a grasp")
    top = float(np.percentile(points[:, 2], 97))
    bottom = float(np.percentile(points[:, 2], 1))
    robot_xy = np.asarray(robot_xy, dtype=float)[:2]
    xy = points[:, :2]
    pointing = None
    # Only a flat top tells a box from a ball here: seen from 0.8 m, a ball's visible half has a
    # crescent footprint, as elongated as a sponge's.
    round_ = not flat_topped(points, top)
    if round_:
        centre, width = silhouette_centre(xy, robot_xy, MASK_SHORTFALL_PX * point_spacing(points))
        bottom = min(bottom, max(top - width, bottom - HIDDEN_BOTTOM_MAX))
        toward = centre - robot_xy
        pads = 0.5 * (top + bottom) - BELOW_MIDDLE
    else:
        # Its axes from its top face: the side faces seen with it turn them by up to 10 degrees.
        face = points[points[:, 2] > top - TOP_FACE_BAND][:, :2]
        face = face if len(face) >= 10 else xy
        _, evecs = np.linalg.eigh(np.cov((face - face.mean(axis=0)).T))
        minor, major = evecs[:, 0], evecs[:, 1]
        centre = face_centre(points, top, minor, major, np.median(xy, axis=0))
        line = (centre - robot_xy) / max(np.linalg.norm(centre - robot_xy), 1e-9)
        along = major if major @ line > 0 else -major
        if math.acos(float(np.clip(along @ line, -1.0, 1.0))) <= TILT_MAX_TURN:
            toward = pointing = along
        else:
            toward = line
        closing = np.array([-toward[1], toward[0]])
        extent = np.percentile((xy - centre) @ closing, [3, 97])
        width = float(extent[1] - extent[0]) + MASK_SHORTFALL_PX * point_spacing(points)
        pads = 0.5 * (top + bottom)
    if width > TILT_MAX_WIDTH:
        raise ValueError(f"object {width * 100:.0f} cm wide: too wide for a tilted grasp")
    toward = toward / max(np.linalg.norm(toward), 1e-9)
    z = max(bottom + TILT_MIN_HEIGHT, pads - GRASP_CENTER_BEYOND_PADS * math.sin(config.tilt))
    if round_ and z + GRASP_CENTER_BEYOND_PADS * math.sin(config.tilt) > pads + TILT_ROUND_SLACK:
        # Pinched above its middle, a ball is squeezed out of the fingers (a 4 cm lemon slipped).
        raise ValueError(f"object {(top - bottom) * 100:.0f} cm tall: too small for a tilted grasp "
                         "(the pads would close above its middle)")
    position = np.array([*(centre + config.side_depth * toward), z])
    return GraspPlan(position, np.array([-toward[1], toward[0]]), top, bottom, False, side=True, width=width,
                     depth=config.side_depth, tilt=config.tilt, pointing=pointing)


# How far (m) above where they should close on a round object a tilted grasp's pads may close:
# a 7 cm apple's pads close 3 mm above that (2 mm below its middle), a 4 cm lemon's 1.8 cm.
TILT_ROUND_SLACK = 0.008
# Farthest (rad) a tilted gripper is turned from the line from the robot to point along an
# elongated object: the wrist's yaw swings the grasp centre about 0.27 m around its axis, so the
# arm's extension makes up for turns this large.
TILT_MAX_TURN = 0.6
# Widest (m) an object may be where a tilted grasp's fingers close. Wider than a level grasp
# takes (the open pads' gap is 16.5 cm): the tilted hold only carries the object a few tens of
# centimetres nearer the base, to be set down and taken again.
TILT_MAX_WIDTH = 0.13
