"""The planner service: demonstrations recorded from the tip stream, turned into stored, versioned plans."""
