"""Symbolic kinematics and dynamics in CasADi: serial chains, the closure and its tree, the small
linear algebra the methods share, and operation counts. Knows nothing of methods or code generation."""
