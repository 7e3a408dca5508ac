"""Seeded generators of entity-tracking trajectories in the MET-Bench record schema."""
