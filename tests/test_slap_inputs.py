"""From clouds to SLAP's model inputs: point caps, the even voxel set P, crops."""

import numpy as np
import pytest
import torch

from perception.pointcloud import BASE_FRAME, PointCloud
from skills.slap.demos import MASK_CHANNEL
from skills.slap.inputs import CropInputConfig, SceneInputConfig, crop_input, nearest_index, scene_input, subsample
from skills.slap.synthetic import synthetic_scene


def test_scene_input_caps_points_and_grows_the_voxel_until_P_fits():
    cloud, _ = synthetic_scene(0, points=6000)
    fine = scene_input(cloud, SceneInputConfig(max_points=6000, voxel_size=0.01, max_tokens=100_000),
                       np.random.default_rng(0))
    capped = scene_input(cloud, SceneInputConfig(max_points=3000, voxel_size=0.01, max_tokens=500),
                         np.random.default_rng(0))
    assert fine.voxel_size == 0.01 and len(fine.xyz) == 6000
    assert len(capped.xyz) == 3000 and len(capped.centres) <= 500 and capped.voxel_size > 0.01
    assert capped.features.shape == (3000, 4) and set(np.unique(capped.features[:, 3].numpy())) <= {0.0, 1.0}
    # P is even: no two centres share a voxel of the final grid
    cells = np.floor(capped.centres.numpy() / capped.voxel_size).astype(int)
    assert len(np.unique(cells, axis=0)) == len(cells)


def test_subsample_prefers_masked_points():
    rng = np.random.default_rng(0)
    mask = np.zeros(10_000, np.float32)
    mask[:1000] = 1
    cloud = PointCloud(rng.uniform(size=(10_000, 3)), np.zeros((10_000, 3), np.uint8), BASE_FRAME, {MASK_CHANNEL: mask})
    plain = subsample(cloud, 2000, np.random.default_rng(1), 1.0)
    favoured = subsample(cloud, 2000, np.random.default_rng(1), 8.0)
    assert len(plain) == len(favoured) == 2000
    assert favoured.channels[MASK_CHANNEL].sum() > 2 * plain.channels[MASK_CHANNEL].sum()


def test_focus_radius_cuts_around_the_masked_points_only_when_asked():
    cloud, handle = synthetic_scene(1, points=4000)
    config = SceneInputConfig(max_points=4000, max_tokens=100_000, focus_radius=0.5)
    focused = scene_input(cloud, config, np.random.default_rng(0))
    centroid = cloud.xyz[cloud.binary(MASK_CHANNEL)].mean(axis=0)
    assert len(focused.xyz) < len(cloud)
    assert float(torch.linalg.norm(focused.xyz - torch.as_tensor(centroid), dim=1).max()) <= 0.5 + 1e-5
    unmasked = cloud.with_channel(MASK_CHANNEL, np.zeros(len(cloud)))
    assert len(scene_input(unmasked, config, np.random.default_rng(0)).xyz) == len(cloud)
    with pytest.raises(ValueError, match="focus_radius"):
        SceneInputConfig(focus_radius=0.0)


def test_crop_input_is_relative_to_its_centre_and_survives_an_empty_crop():
    cloud, handle = synthetic_scene(2, points=4000)
    crop = crop_input(cloud, handle, CropInputConfig(), np.random.default_rng(0))
    expected = cloud.within(handle, 0.1).sum()
    assert len(crop.xyz) == min(expected, 1024) and expected > 0
    assert float(torch.linalg.norm(crop.xyz, dim=1).max()) <= 0.1 + 1e-5
    assert len(crop.centres2) <= len(crop.centres1)
    empty = crop_input(cloud, np.array([50.0, 50.0, 50.0]), CropInputConfig(), np.random.default_rng(0))
    assert empty.xyz.tolist() == [[0.0, 0.0, 0.0]] and empty.features.abs().sum() == 0
    assert empty.centres1.shape == empty.centres2.shape == (1, 3)
    from skills.slap.relative_action import RelativeActionConfig, RelativeActionPredictor

    pos, q, g = RelativeActionPredictor(RelativeActionConfig())(empty, torch.zeros(384), torch.zeros(8), 3)
    assert pos.shape == (3, 3) and bool(torch.isfinite(pos).all() and torch.isfinite(q).all())


def test_nearest_index_is_the_closest_centre():
    centres = torch.tensor([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0]])
    assert nearest_index(centres, np.array([0.9, 0.2, 0.0])) == 1


def test_training_caches_cap_the_scene_and_keep_the_crop_region_whole():
    from skills.slap.datasets import capped_scene, local_scene
    from skills.slap.synthetic import synthetic_demo

    demo = synthetic_demo(0, points=5000)
    capped = capped_scene(demo, 1000, np.random.default_rng(0))
    assert len(capped.cloud) == 1000 and capped.skill == demo.skill
    np.testing.assert_array_equal(capped.positions, demo.positions)
    local = local_scene(demo, 0.15)
    assert len(local.cloud) == demo.cloud.within(demo.interaction_point, 0.15).sum() > 0
    assert capped_scene(demo, 10_000, np.random.default_rng(0)) is demo
