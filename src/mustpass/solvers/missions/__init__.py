"""Constrained mission engines: time windows, service times, precedence, optional waypoints with
rewards, a budget and an open end, over an index-based problem."""
