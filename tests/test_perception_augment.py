"""SLAP's augmentations, each checked for the property that makes it a valid training transform."""

import math

import numpy as np
import pytest

from perception.augment import (
    AdditiveNoise,
    Compose,
    EllipticalDropout,
    GammaNoise,
    RandomCrop,
    RotateZ,
    Sample,
    augment_image,
    rasterize,
    slap_cloud_augmentation,
    slap_depth_augmentation,
)
from perception.pointcloud import ODOM_FRAME, PointCloud
from worlds.observation import CameraImage, frozen_array

SHAPE = (240, 424)


def depth_image(seed=0):
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.5, 3.0, SHAPE).astype(np.float32)
    depth[rng.uniform(size=SHAPE) < 0.1] = 0.0
    return depth


def scene(n=4000, seed=0):
    """A cloud of a 4 x 4 m room patch, an interaction point on it and one keyframe pose."""
    rng = np.random.default_rng(seed)
    xyz = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(0, 1, n)])
    rgb = rng.integers(0, 256, (n, 3)).astype(np.uint8)
    cloud = PointCloud(xyz, rgb, ODOM_FRAME, {"semantic": (rng.uniform(size=n) < 0.05)})
    label = xyz[7].astype(np.float64)
    pose = np.eye(4)
    pose[:3, 3] = label + [0.0, 0.1, 0.2]
    return Sample(cloud, label[None], pose[None])


def test_elliptical_dropout_only_removes_depth_in_poisson_many_ellipses():
    drop = EllipticalDropout()
    depth = depth_image()
    out = drop(depth, np.random.default_rng(1))
    changed = out != depth
    assert changed.any() and np.all(out[changed] == 0.0), "only ever zeroes pixels"
    assert np.array_equal(out, drop(depth, np.random.default_rng(1))), "same seed, same holes"
    counts = [len(drop.sample(SHAPE, np.random.default_rng(s))) for s in range(600)]
    assert np.mean(counts) == pytest.approx(10.0, abs=0.5)
    assert np.var(counts) == pytest.approx(10.0, rel=0.3), "Poisson: variance equals mean"
    assert np.array_equal(EllipticalDropout(mean_count=0.0)(depth, np.random.default_rng(2)), depth)


def test_rasterized_ellipses_have_their_area_and_orientation():
    from perception.augment import Ellipse

    e = Ellipse(row=120.0, col=200.0, a=30.0, b=10.0, angle=0.0)
    mask = rasterize([e], SHAPE)
    assert mask.sum() == pytest.approx(math.pi * 30 * 10, rel=0.02)
    rows, cols = np.nonzero(mask)
    assert np.ptp(cols) > 2.5 * np.ptp(rows), "a = 30 lies along the columns at angle 0"
    turned = rasterize([Ellipse(120.0, 200.0, 30.0, 10.0, math.pi / 2)], SHAPE)
    rows, cols = np.nonzero(turned)
    assert np.ptp(rows) > 2.5 * np.ptp(cols)
    assert not rasterize([Ellipse(-50.0, -50.0, 5.0, 5.0, 0.0)], SHAPE).any(), "off-image ellipses do nothing"


def test_gamma_noise_scales_depth_with_unit_mean_and_keeps_holes():
    noise = GammaNoise(shape=1000.0)
    depth = depth_image()
    valid = depth > 0
    for s in range(3):
        out = noise(depth, np.random.default_rng(s))
        assert np.all(out[~valid] == 0.0)
        assert np.ptp(out[valid] / depth[valid]) < 1e-5, "one factor per image"
    factors = [float(noise(np.ones((2, 2), np.float32), np.random.default_rng(s))[0, 0]) for s in range(2000)]
    assert np.mean(factors) == pytest.approx(1.0, abs=0.003)
    assert np.std(factors) == pytest.approx(1 / math.sqrt(1000.0), rel=0.1)
    per_pixel = GammaNoise(shape=100.0, per_pixel=True)(depth, np.random.default_rng(0))
    ratio = per_pixel[valid] / depth[valid]
    assert ratio.std() == pytest.approx(0.1, rel=0.1) and np.all(per_pixel[~valid] == 0.0)


def test_augment_image_changes_depth_only():
    rng = np.random.default_rng(0)
    image = CameraImage("head_camera", frozen_array(rng.integers(0, 255, (*SHAPE, 3)).astype(np.uint8)),
                        frozen_array(depth_image()), frozen_array(np.ones(SHAPE, np.int32)),
                        frozen_array(np.eye(3)), frozen_array(np.eye(4)))
    out = augment_image(image, slap_depth_augmentation(), np.random.default_rng(3))
    assert not np.array_equal(out.depth, image.depth) and not out.depth.flags.writeable
    for name in ("rgb", "segmentation", "intrinsics", "pose"):
        assert getattr(out, name) is getattr(image, name)


def test_additive_noise_jitters_points_not_labels():
    sample = scene()
    out = AdditiveNoise(sigma_range=(0.004, 0.004))(sample, np.random.default_rng(0))
    d = out.cloud.xyz - sample.cloud.xyz
    assert np.abs(d.mean(axis=0)).max() < 0.0005
    assert d.std() == pytest.approx(0.004, rel=0.05)
    assert np.array_equal(out.points, sample.points) and np.array_equal(out.poses, sample.poses)
    assert np.array_equal(out.cloud.rgb, sample.cloud.rgb)
    assert np.array_equal(out.cloud.channels["semantic"], sample.cloud.channels["semantic"])
    sigmas = [AdditiveNoise()(sample, np.random.default_rng(s)).cloud.xyz - sample.cloud.xyz for s in range(40)]
    stds = [float(x.std()) for x in sigmas]
    assert max(stds) <= 0.0051 and max(stds) - min(stds) > 0.002, "sigma ~ U(0, 5 mm)"


def test_rotation_moves_the_label_with_the_scene():
    sample = scene()
    rot = RotateZ()
    angles = []
    for s in range(200):
        out = rot(sample, np.random.default_rng(s))
        # Rigid about z: heights, and distances from the label to every point, are preserved.
        assert np.allclose(out.cloud.xyz[:, 2], sample.cloud.xyz[:, 2], atol=1e-5)
        assert np.allclose(out.points[:, 2], sample.points[:, 2])
        before = np.linalg.norm(sample.cloud.xyz - sample.points[0], axis=1)
        after = np.linalg.norm(out.cloud.xyz - out.points[0], axis=1)
        assert np.allclose(before, after, atol=1e-4)
        # The label stays on the same scene point (point 7), and the keyframe keeps its offset.
        assert out.cloud.nearest(out.points[0]) == 7
        assert np.allclose(out.poses[0, :3, 3] - out.points[0],
                           out.poses[0, :3, :3] @ np.array([0.0, 0.1, 0.2]), atol=1e-9)
        v0 = sample.cloud.xyz[1] - sample.cloud.xyz[0]
        v1 = out.cloud.xyz[1] - out.cloud.xyz[0]
        angle = math.atan2(v1[1], v1[0]) - math.atan2(v0[1], v0[0])
        angles.append((angle + math.pi) % (2 * math.pi) - math.pi)
        assert np.allclose(out.poses[0, :3, :3], np.array(
            [[math.cos(angles[-1]), -math.sin(angles[-1]), 0], [math.sin(angles[-1]), math.cos(angles[-1]), 0],
             [0, 0, 1]]), atol=1e-4)
    assert max(np.abs(angles)) <= math.pi / 4 + 1e-4
    assert min(angles) < -0.6 and max(angles) > 0.6, "uses the whole +-45 degree range"
    about_label = RotateZ(centre="label")(sample, np.random.default_rng(0))
    assert np.allclose(about_label.points, sample.points)


def test_random_crop_keeps_the_interaction_point_and_crops_three_times_in_four():
    sample = scene(n=20000)
    label = sample.points[0]
    crop = RandomCrop()
    cropped = 0
    for s in range(400):
        out = crop(sample, np.random.default_rng(s))
        assert np.array_equal(out.points, sample.points) and np.array_equal(out.poses, sample.poses)
        dist = np.linalg.norm(out.cloud.xyz - label, axis=1)
        near = np.linalg.norm(sample.cloud.xyz - label, axis=1) <= 0.5
        assert out.cloud.nearest(label) == int(np.argmin(np.linalg.norm(out.cloud.xyz - label, axis=1)))
        if len(out.cloud) < len(sample.cloud):
            cropped += 1
            assert dist.max() <= 3.0, "radius <= 2 m about a centre within 1 m of the label"
            assert (dist <= 0.5).sum() == near.sum(), "the label's neighbourhood is always kept"
        else:
            assert out.cloud is sample.cloud
    assert cropped / 400 == pytest.approx(0.75, abs=0.07)
    always = RandomCrop(probability=1.0, radius_range=(1.0, 1.0), jitter_sigma=0.0)(sample, np.random.default_rng(0))
    assert np.linalg.norm(always.cloud.xyz - label, axis=1).max() <= 1.0 + 1e-6
    with pytest.raises(ValueError, match="interaction point"):
        crop(Sample(sample.cloud), np.random.default_rng(0))


def test_compose_is_sequential_and_reproducible():
    sample = scene()
    pipeline = slap_cloud_augmentation()
    a = pipeline(sample, np.random.default_rng(5))
    b = pipeline(sample, np.random.default_rng(5))
    assert np.array_equal(a.cloud.xyz, b.cloud.xyz) and np.array_equal(a.points, b.points)
    rng = np.random.default_rng(5)
    manual = sample
    for t in (AdditiveNoise(), RotateZ(), RandomCrop()):
        manual = t(manual, rng)
    assert np.array_equal(manual.cloud.xyz, a.cloud.xyz)
    assert Compose(())(sample, np.random.default_rng(0)) is sample
    with pytest.raises(TypeError):
        Compose((1,))


def test_augmentations_reject_bad_parameters():
    with pytest.raises(ValueError):
        EllipticalDropout(mean_count=-1)
    with pytest.raises(ValueError):
        EllipticalDropout(semi_axis_range=(5.0, 1.0))
    with pytest.raises(ValueError):
        GammaNoise(shape=0.0)
    with pytest.raises(ValueError):
        AdditiveNoise(sigma_range=(0.01, 0.0))
    with pytest.raises(ValueError, match="centre"):
        RotateZ(centre="middle")
    with pytest.raises(ValueError):
        RandomCrop(probability=1.5)
    with pytest.raises(ValueError):
        RandomCrop(radius_range=(0.0, 1.0))
