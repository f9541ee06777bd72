"""Labelled detector datasets on disk (B.4): the format training and evaluation read.

Collecting them needs the sim, so it lives outside the services: ``collection/detector_frames.py``.
"""
