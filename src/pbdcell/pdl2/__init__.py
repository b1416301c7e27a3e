"""PDL2 for Comau controllers: the program emitter and our structural linter."""
