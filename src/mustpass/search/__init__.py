"""Search components shared by solvers: heuristics, bounds, orderings."""
