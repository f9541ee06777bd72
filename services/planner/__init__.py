"""Planner service: the LLM plans the next skill and its constraints (paper 4.1, 4.2, appendix D)."""
