"""Skill controllers that step with the physics: a scene-agnostic base and one module per robot family."""
