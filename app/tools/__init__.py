"""Tools around the planner: CAD import, the peer benchmark, kernel warm-up."""
