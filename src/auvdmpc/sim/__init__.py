"""Simulation layer: the true plant (:mod:`auvdmpc.sim.plant`) and the closed loop."""
