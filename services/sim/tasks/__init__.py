"""Tasks: goal, instruction ↔ parameters, success from ground truth; one module per scene."""
