"""Skills: registry, heuristic skills (search, goto, pick, place) and learned SLAP skills."""
