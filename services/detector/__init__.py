"""Detector service: a VLM answers one yes/no question per constraint on a frame (paper 4.3, C.3)."""
