"""Perception: RGB-D to point clouds, voxelization, augmentation, detection, maps.

Modules:
    pointcloud  `PointCloud`, deprojection with the kinematic camera pose, odometry <-> base
                frame, merging views, voxelization (1 mm de-duplication, SLAP's 5 mm set P).
    scan        the predefined head scan (`head_scan`) and its merged base-frame cloud (`scan_cloud`).
    augment     SLAP's training augmentations as composable, seeded transforms.
    text        MiniLM sentence embeddings for matching words.
    detector    `SegmentationDetector`, the Detic stand-in with its noise model.
    maps        2D occupancy / explored-area grid and the instance map.

Perception sees what a robot sees (an `Observation`). The one exception is the detector's
sensor model, which is handed the segmentation labels by its caller. Heavy libraries (open3d,
sentence-transformers) are imported on first use, so importing this package is cheap.
"""

from perception.augment import Compose, Sample, slap_cloud_augmentation, slap_depth_augmentation
from perception.detector import Detection, DetectorConfig, NoiseModel, SegmentationDetector
from perception.maps import InstanceMap, InstanceMapConfig, OccupancyConfig, OccupancyMap
from perception.pointcloud import (
    BASE_FRAME,
    DEDUP_VOXEL,
    ODOM_FRAME,
    SLAP_VOXEL,
    PointCloud,
    deproject,
    merge_views,
    observation_cloud,
    to_base,
    to_odom,
    voxelize,
)
from perception.scan import HeadScanConfig, ScanResult, head_scan, scan_cloud

__all__ = ["BASE_FRAME", "DEDUP_VOXEL", "ODOM_FRAME", "SLAP_VOXEL", "Compose", "Detection", "DetectorConfig",
           "HeadScanConfig", "InstanceMap", "InstanceMapConfig", "NoiseModel", "OccupancyConfig", "OccupancyMap",
           "PointCloud", "Sample", "ScanResult", "SegmentationDetector", "deproject", "head_scan", "merge_views",
           "observation_cloud", "scan_cloud", "slap_cloud_augmentation", "slap_depth_augmentation", "to_base",
           "to_odom", "voxelize"]
