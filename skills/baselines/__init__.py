"""Baselines SLAP is compared with: a PerAct-style voxel policy (`peract`, `peract_training`, `peract_policy`)."""
