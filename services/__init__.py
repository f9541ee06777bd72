"""The three model/sim microservices (planner, detector, sim) and the kit they share."""
