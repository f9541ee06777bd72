"""The compact detector: a small question-conditioned CNN trained on labelled sim frames."""
