"""The orchestrator: runs DoReMi episodes over the planner, detector and sim services (Algorithm 1)."""
