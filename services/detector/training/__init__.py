"""Training and evaluation of the detector's models (paper 5.2.2, B.4, C.3)."""
