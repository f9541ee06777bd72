"""Data collection: scripted sim episodes recorded as other services' training data.

Services never import each other; this package may import both: it drives
the sim in process (``services.sim.runner``) and writes the detector's dataset format
(``services.detector.dataset.format``). ``detector_frames.py`` collects labelled detector frames
(``doremi dataset collect``, paper B.4); ``cli.py`` registers the command.
"""
