"""Solver methods; each module registers itself with :mod:`covplan.solvers.registry`."""
