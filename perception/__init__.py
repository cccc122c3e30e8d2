"""Perception: RGB-D to point clouds, voxelization, augmentation, detection, maps."""
