"""Labelled detector datasets: frames from the sim with ground-truth constraint answers (B.4)."""
