"""Heuristic skills: search and goto, top-down pick, place on a surface, take from the person."""
