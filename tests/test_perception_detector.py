"""The Detic stand-in: words matched by embeddings, masks and centroids from the frame, and a noise
model whose rates are what its documentation says."""

import re
from pathlib import Path

import numpy as np
import pytest
from helpers import face_open_floor, place_on_floor_ahead

from perception.detector import (
    DetectorConfig,
    NoiseModel,
    SegmentationDetector,
    erode,
    labels_from_ground_truth,
    semantic_mask,
)
from perception.maps import InstanceMap
from perception.pointcloud import deproject
from perception.text import TextEncoder
from worlds import RobotCommand, make

STAGED = {"bottle": (1.1, 0.3), "cup": (1.1, 0.0), "mug": (1.25, -0.3), "lemon": (0.9, -0.15), "sponge": (1.4, 0.15)}


@pytest.fixture(scope="module")
def encoder():
    return TextEncoder()


@pytest.fixture(scope="module")
def staged():
    """Five objects on the floor in front of the robot, the head looking at them."""
    w = make(seed=2, render_gripper_camera=False)
    face_open_floor(w)
    w.step(RobotCommand(head_pan=0.0, head_tilt=-0.7), 1.5)
    place_on_floor_ahead(w, STAGED)
    obs = w.observe()
    yield w, obs
    w.close()


def seg_id(world, name):
    return next(i for i, (n, _) in world.ground_truth().instance_labels().items() if n == name)


def perfect(world, encoder, **config):
    return SegmentationDetector.for_world(world, DetectorConfig(noise=NoiseModel.off(), **config), encoder)


def test_a_perfect_detector_finds_the_object_with_its_mask_and_centroid(staged, encoder):
    w, obs = staged
    det = perfect(w, encoder)
    found = det.detect(obs.head, "bottle")
    assert len(found) == 1
    d = found[0]
    assert d.category == "bottle" and d.camera == "head_camera" and 0.9 < d.score <= 1.0
    assert np.array_equal(d.mask, obs.head.segmentation == seg_id(w, "bottle"))
    assert d.instance_id == seg_id(w, "bottle") and d.pixels == d.mask.sum()
    # The centroid of the visible surface lies within the bottle's radius of its centre of mass.
    assert np.linalg.norm(d.centroid - w.ground_truth().object_com("bottle")) < 0.05
    for name in STAGED:
        (d,) = det.detect(obs.head, name)
        assert np.linalg.norm(d.centroid[:2] - w.ground_truth().object_com(name)[:2]) < 0.06, name


def test_queries_match_category_names_by_meaning(staged, encoder):
    w, obs = staged
    det = perfect(w, encoder)
    ids = {name: seg_id(w, name) for name in STAGED}
    assert [d.instance_id for d in det.detect(obs.head, "water bottle")] == [ids["bottle"]]
    assert [d.instance_id for d in det.detect(obs.head, "the lemon")] == [ids["lemon"]]
    assert [d.instance_id for d in det.detect(obs.head, "cup")] == [ids["cup"]], "a cup is not a mug"
    assert [d.instance_id for d in det.detect(obs.head, "mug")] == [ids["mug"]]
    both = det.detect(obs.head, ["cup", "mug", "sponge"])
    assert {(d.category, d.instance_id) for d in both} == {("cup", ids["cup"]), ("mug", ids["mug"]),
                                                           ("sponge", ids["sponge"])}
    assert det.detect(obs.head, "refrigerator") == [], "no fridge in view"
    labels = w.ground_truth().instance_labels()
    in_view = {labels[int(i)] for i in np.unique(obs.head.segmentation) if int(i) in labels}
    furniture = sorted(c for n, c in in_view if c in ("wall", "floor"))
    assert furniture, "the walls or the floor are in view"
    kind = furniture[0]
    expected = {seg_id(w, n) for n, c in in_view if c == kind}
    assert {d.instance_id for d in det.detect(obs.head, kind)} == expected
    with pytest.raises(ValueError, match="non-empty"):
        det.detect(obs.head, "")


def test_small_segments_fall_under_the_confidence_threshold(staged, encoder):
    w, obs = staged
    lemon_pixels = int((obs.head.segmentation == seg_id(w, "lemon")).sum())
    assert perfect(w, encoder).detect(obs.head, "lemon")
    # With a size scale of 4x the lemon's area, its confidence is 1 - exp(-1/4) < 0.5: dropped.
    assert perfect(w, encoder, area_scale=4.0 * lemon_pixels).detect(obs.head, "lemon") == []
    scores = {d.category: d.score for d in perfect(w, encoder).detect(obs.head, ["lemon", "bottle"])}
    assert scores["lemon"] < scores["bottle"]


def test_label_source_is_all_the_detector_knows(staged, encoder):
    w, obs = staged
    labels = labels_from_ground_truth(w.ground_truth())
    renamed = {i: ("flask" if c == "bottle" else c) for i, c in labels.items()}
    det = SegmentationDetector(renamed, DetectorConfig(noise=NoiseModel.off()), encoder)
    assert [d.instance_id for d in det.detect(obs.head, "flask")] == [seg_id(w, "bottle")]
    assert SegmentationDetector({}, DetectorConfig(noise=NoiseModel.off()), encoder).detect(obs.head, "bottle") == []


def test_only_the_detector_reads_ground_truth():
    """DESIGN.md: perception sees observations; the detector's sensor model is the one exception."""
    root = Path(__file__).resolve().parents[1] / "perception"
    for path in root.glob("*.py"):
        text = path.read_text()
        if path.name != "detector.py":
            assert not re.search(r"ground_truth|instance_labels|\.model\b|\.data\b|mujoco", text), path.name


def test_noise_model_rates_are_as_documented(staged, encoder):
    w, obs = staged
    noise = NoiseModel()
    assert (noise.miss_rate, noise.false_positive_rate, noise.erosion_px) == (0.10, 0.05, (1, 2))
    det = SegmentationDetector.for_world(w, DetectorConfig(), encoder)
    ids = {seg_id(w, n) for n in ("bottle", "cup")}
    calls, misses, false_positives = 400, 0, 0
    rng = np.random.default_rng(0)
    for _ in range(calls):
        found = det.detect(obs.head, ["bottle", "cup"], rng)
        got = {d.instance_id for d in found}
        misses += len(ids - got)
        false_positives += sum(d.instance_id not in ids for d in found)
    assert misses / (2 * calls) == pytest.approx(0.10, abs=0.035)
    # One draw per query per call: two queries, 5 % each.
    assert false_positives / (2 * calls) == pytest.approx(0.05, abs=0.025)


def test_false_positives_are_other_visible_segments_reported_as_the_query(staged, encoder):
    w, obs = staged
    det = SegmentationDetector.for_world(w, DetectorConfig(noise=NoiseModel(
        miss_rate=1.0, false_positive_rate=1.0, erosion_px=(0, 0), score_sigma=0.0)), encoder)
    found = det.detect(obs.head, "bottle", np.random.default_rng(0))
    assert len(found) == 1
    d = found[0]
    assert d.category == "bottle" and d.instance_id != seg_id(w, "bottle")
    assert d.score >= det.config.score_threshold
    assert 10 <= d.pixels <= det.config.noise.false_positive_max_pixels
    assert np.array_equal(d.mask, obs.head.segmentation == d.instance_id)


def test_masks_are_eroded_inside_the_true_segment(staged, encoder):
    w, obs = staged
    det = SegmentationDetector.for_world(w, DetectorConfig(noise=NoiseModel(
        miss_rate=0.0, false_positive_rate=0.0, erosion_px=(2, 2), score_sigma=0.0)), encoder)
    (d,) = det.detect(obs.head, "bottle", np.random.default_rng(0))
    truth = obs.head.segmentation == seg_id(w, "bottle")
    assert np.all(truth[d.mask]) and d.pixels < truth.sum()
    assert np.array_equal(d.mask, erode(truth, 2))
    square = np.zeros((9, 9), bool)
    square[2:7, 2:7] = True
    assert erode(square, 1).sum() == 9 and erode(square, 2).sum() == 1
    assert erode(np.ones((4, 4), bool), 3).all(), "image borders do not erode"


def test_detections_are_reproducible_from_a_seed(staged, encoder):
    w, obs = staged
    det = SegmentationDetector.for_world(w, DetectorConfig(seed=3), encoder)
    first = [det.detect(obs.head, list(STAGED)) for _ in range(20)]
    det.reset(3)
    again = [det.detect(obs.head, list(STAGED)) for _ in range(20)]
    assert [[(d.instance_id, d.score) for d in f] for f in first] == [[(d.instance_id, d.score) for d in f]
                                                                      for f in again]
    a = det.detect(obs.head, list(STAGED), np.random.default_rng(9))
    b = det.detect(obs.head, list(STAGED), np.random.default_rng(9))
    assert [(d.instance_id, d.score, d.pixels) for d in a] == [(d.instance_id, d.score, d.pixels) for d in b]


def test_semantic_channel_marks_the_query_points(staged, encoder):
    w, obs = staged
    det = perfect(w, encoder)
    channel = det.semantic_channel(obs.head, "bottle")
    assert channel.dtype == bool and channel.shape == obs.head.shape
    cloud = deproject(obs.head, channels={"semantic": channel})
    on = cloud.binary("semantic")
    assert on.sum() == int((channel & (obs.head.depth > 0.1)).sum()) > 100
    com = w.ground_truth().object_com("bottle")
    assert np.linalg.norm(cloud.xyz[on] - com, axis=1).max() < 0.15
    assert np.array_equal(semantic_mask(det.detect(obs.head, ["bottle", "cup"]), obs.head.shape),
                          channel | det.semantic_channel(obs.head, "cup"))


def test_detector_config_rejects_bad_values():
    with pytest.raises(ValueError, match="miss_rate"):
        NoiseModel(miss_rate=1.5)
    with pytest.raises(ValueError, match="erosion_px"):
        NoiseModel(erosion_px=(2, 1))
    with pytest.raises(ValueError, match="score_threshold"):
        DetectorConfig(score_threshold=2.0)
    with pytest.raises(ValueError, match="match_threshold"):
        DetectorConfig(match_threshold=1.5)
    assert not NoiseModel.off().enabled and NoiseModel().enabled


def test_detections_over_a_head_sweep_make_one_instance_per_object(encoder):
    staged = {"bottle": (1.1, 0.3), "cup": (1.1, 0.0), "sponge": (1.4, 0.15)}
    w = make(seed=2, render_gripper_camera=False)
    try:
        face_open_floor(w)
        w.step(RobotCommand(head_pan=0.0, head_tilt=-0.7), 1.5)
        place_on_floor_ahead(w, staged)
        det = SegmentationDetector.for_world(w, DetectorConfig(noise=NoiseModel.off()), encoder)
        imap = InstanceMap()
        for pan in (0.2, 0.0, -0.2):
            w.step(RobotCommand(head_pan=pan, head_tilt=-0.7), 1.0)
            obs = w.observe()
            imap.update(det.detect(obs.head, list(staged)), obs.proprio.time)
        for name in staged:
            (inst,) = imap.instances(name)
            assert inst.observations == 3
            assert np.linalg.norm(inst.position[:2] - w.ground_truth().object_com(name)[:2]) < 0.06, name
    finally:
        w.close()


def test_a_look_for_one_object_also_maps_the_plan_s_other_nouns_but_returns_only_it(staged, encoder):
    from skills.world_model import WorldModel

    w, obs = staged
    model = WorldModel(perfect(w, encoder), also_look_for=("cup", "sponge", "bottle"))
    returned = model.update(obs, ["bottle"])
    assert [d.category for d in returned] == ["bottle"], "a caller looking for the bottle gets only the bottle"
    for name in ("bottle", "cup", "sponge"):
        (inst,) = model.instances.instances(name)
        assert np.linalg.norm(inst.position[:2] - w.ground_truth().object_com(name)[:2]) < 0.06, name
    assert not model.instances.instances("mug"), "what no one looks for stays off the map"
    plain = WorldModel(perfect(w, encoder))
    plain.update(obs, ["bottle"])
    assert not plain.instances.instances("cup"), "without the plan's nouns only the query is mapped"
