"""SLAP skills: keyframe demonstrations, the interaction predictor (pi_I), the relative action
predictor (pi_R), their training and the skills that run them."""
