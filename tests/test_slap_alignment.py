"""Face-aligned crops for pi_R: the turns, the face direction, the demos, and a policy whose
keyframes turn with the scene."""

import dataclasses
import math

import numpy as np
import pytest

from perception.pointcloud import PointCloud
from skills.slap.alignment import (
    FaceAlignment,
    aligned_demo,
    face_alignment,
    face_yaw,
    turn_points,
    turn_quaternions,
)
from skills.slap.approach import FaceConfig
from skills.slap.demos import DemoFile, load_demos
from skills.slap.inputs import SceneInputConfig
from skills.slap.interaction import InteractionConfig
from skills.slap.policy import SlapPolicy
from skills.slap.relative_action import RelativeActionConfig
from skills.slap.synthetic import synthetic_demo
from skills.slap.training import FitConfig, SlapTrainConfig, train_slap
from tests.slap_fakes import HashEmbedder
from tests.test_slap_training import TINY_ENCODER


def _turned(cloud: PointCloud, centre, yaw: float) -> PointCloud:
    return PointCloud(turn_points(cloud.xyz, centre, yaw), cloud.rgb, cloud.frame, cloud.channels)


def test_turns_by_hand():
    np.testing.assert_allclose(turn_points([[1.0, 0.0, 0.5]], [0.0, 0.0, 0.0], math.pi / 2), [[0.0, 1.0, 0.5]],
                               atol=1e-6)
    # about (1, 1, 0): (2, 1, 0.3) is 1 m along +x from it, a quarter turn puts it 1 m along +y
    np.testing.assert_allclose(turn_points([[2.0, 1.0, 0.3]], [1.0, 1.0, 0.0], math.pi / 2), [[1.0, 2.0, 0.3]],
                               atol=1e-6)
    q = turn_quaternions(np.array([[1.0, 0.0, 0.0, 0.0]]), math.pi / 2)
    np.testing.assert_allclose(q, [[math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]], atol=1e-6)
    rng = np.random.default_rng(0)
    q = rng.normal(size=(5, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    np.testing.assert_allclose(turn_quaternions(turn_quaternions(q, 0.7), -0.7), q, atol=1e-5)


def test_the_face_direction_is_the_fronts_normal_and_turns_with_the_scene():
    demo = synthetic_demo(3)
    config = FaceConfig()
    # the synthetic cabinet front is a plane x = const before the robot: its outward normal is -x
    yaw = face_yaw(demo.cloud, demo.interaction_point, config)
    assert abs(math.remainder(yaw - math.pi, 2 * math.pi)) < math.radians(2)
    turned = face_yaw(_turned(demo.cloud, demo.interaction_point, 0.5), demo.interaction_point, config)
    assert math.remainder(turned - yaw - 0.5, 2 * math.pi) == pytest.approx(0.0, abs=math.radians(1))


def test_an_aligned_demo_faces_plus_x_and_keeps_its_offsets():
    demo = synthetic_demo(5)
    config = FaceConfig()
    yaw = face_yaw(demo.cloud, demo.interaction_point, config)
    aligned = aligned_demo(demo, yaw)
    np.testing.assert_array_equal(aligned.interaction_point, demo.interaction_point)
    before = np.linalg.norm(demo.positions - demo.interaction_point, axis=1)
    after = np.linalg.norm(aligned.positions - aligned.interaction_point, axis=1)
    np.testing.assert_allclose(after, before, atol=1e-6)
    # the synthetic pull goes straight back from the front, along its outward normal (-x in the base
    # frame): aligned, along +x
    pull = aligned.positions[2] - aligned.positions[1]
    assert pull[0] > 0.2 and abs(pull[1]) < 1e-4


def test_alignment_covers_skills_whose_faces_fit_and_round_trips():
    demos = [synthetic_demo(s) for s in range(3)]
    # a scene with the mask on nothing but scattered points has no face
    rng = np.random.default_rng(1)
    blob = PointCloud(rng.uniform(0.5, 0.6, size=(400, 3)).astype(np.float32), np.zeros((400, 3), np.uint8),
                      "base", {"semantic": np.ones(400, np.float32)})
    faceless = [synthetic_demo(s, "pour_into", "pour it into the bowl") for s in range(2)]
    faceless = [dataclasses.replace(d, cloud=blob, interaction_point=np.full(3, 0.55, np.float32)) for d in faceless]
    alignment = face_alignment(demos + faceless, FaceConfig(), min_share=0.9, min_spread=0.0)
    assert set(alignment.fallback_yaw) == {"open_drawer"}
    assert abs(math.remainder(alignment.fallback_yaw["open_drawer"] - math.pi, 2 * math.pi)) < math.radians(2)
    again = FaceAlignment.from_meta(alignment.to_meta())
    assert again == alignment and FaceAlignment.from_meta(None) is None
    # a failed fit at run time stands in the demos' median
    yaw, fitted = alignment.yaw("open_drawer", blob, np.full(3, 0.55, np.float32))
    assert not fitted and yaw == alignment.fallback_yaw["open_drawer"]
    with pytest.raises(KeyError, match="not a face-aligned skill"):
        alignment.yaw("pour_into", blob, np.zeros(3))
    with pytest.raises(ValueError, match="min_share"):
        face_alignment(demos, FaceConfig(), min_share=0.0)


def test_only_skills_whose_demos_faced_several_ways_are_aligned():
    """Every synthetic front faces the robot straight on: the base frame is the face's already.
    Turned by -0.2, 0 and +0.2 rad about their handles, their directions spread 0.36 rad (5-95 %)."""
    demos = [synthetic_demo(s) for s in range(3)]
    assert face_alignment(demos, FaceConfig(), min_spread=0.2).fallback_yaw == {}
    turned = [dataclasses.replace(d, cloud=_turned(d.cloud, d.interaction_point, t))
              for d, t in zip(demos, (-0.2, 0.0, 0.2), strict=True)]
    alignment = face_alignment(turned, FaceConfig(), min_spread=0.2)
    assert set(alignment.fallback_yaw) == {"open_drawer"}
    assert abs(math.remainder(alignment.fallback_yaw["open_drawer"] - math.pi, 2 * math.pi)) < math.radians(2)
    with pytest.raises(ValueError, match="min_spread"):
        face_alignment(demos, FaceConfig(), min_spread=-0.1)


def test_an_aligned_policy_turns_its_keyframes_with_the_scene(tmp_path):
    folder = tmp_path / "demos"
    folder.mkdir()
    with DemoFile(folder / "demos.h5", "a") as f:
        for seed in range(4):
            f.write(f"open_drawer/seed_{seed:05d}", synthetic_demo(seed, points=1500))
    demos = load_demos(folder)
    config = SlapTrainConfig(
        models=("interaction", "relative_action"), seed=0, progress=False, val_fraction=0.25,
        scene_inputs=SceneInputConfig(max_points=1500, max_tokens=256),
        interaction=InteractionConfig(TINY_ENCODER, score_hidden=16),
        relative_action=RelativeActionConfig(sa1_hidden=(16, 16), sa2_hidden=(16, 32), global_hidden=(32, 32),
                                             decoder={"hidden": 32}),
        interaction_fit=FitConfig(epochs=1, batch_size=2), relative_fit=FitConfig(epochs=2, batch_size=2),
        face_aligned_spread=0.0)  # the synthetic fronts all face the robot straight on
    train_slap(demos, tmp_path / "run", config, embedder=HashEmbedder())
    policy = SlapPolicy(tmp_path / "run", embedder=HashEmbedder())
    assert policy.alignment is not None and policy.alignment.aligned("open_drawer")

    demo = demos[0]
    language = policy.embedder.embed(demo.instruction)
    p = demo.interaction_point
    pos, q, _, yaw, fitted = policy.predict_keyframes(demo.cloud, p, language, demo.proprio, 3, skill="open_drawer")
    assert fitted and abs(math.remainder(yaw - math.pi, 2 * math.pi)) < math.radians(2)
    turn = 0.4
    pos2, q2, _, yaw2, _ = policy.predict_keyframes(_turned(demo.cloud, p, turn), p, language, demo.proprio, 3,
                                                    skill="open_drawer")
    assert math.remainder(yaw2 - yaw - turn, 2 * math.pi) == pytest.approx(0.0, abs=math.radians(0.5))
    # the same crop in the face's frame, so the same keyframes, turned with the scene
    np.testing.assert_allclose(pos2, turn_points(pos, p, turn), atol=3e-3)
    assert np.abs(np.sum(q2 * turn_quaternions(q, turn), axis=1)).min() > 0.999
    # in the base frame (no skill named) the turned scene's keyframes do not turn with it
    base, *_ = policy.predict_keyframes(demo.cloud, p, language, demo.proprio, 3)
    base2, *_ = policy.predict_keyframes(_turned(demo.cloud, p, turn), p, language, demo.proprio, 3)
    assert np.abs(base2 - turn_points(base, p, turn)).max() > 3e-3
