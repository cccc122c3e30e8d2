"""Training machinery shared by every learned model: one optimisation loop (`fit`) with its
config and record, and the training summary file. What differs between models (their examples,
losses and logged figures) stays with each model's trainer."""
