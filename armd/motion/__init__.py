"""Motion planning in time: synchronised joint profiles, stops, and straight Cartesian lines."""
