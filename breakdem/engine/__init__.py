"""The DEM engine: :class:`~breakdem.engine.simulation.Simulation` and what it is made of
(the Taichi backend, the neighbour grid's cell order, wall surfaces, state save/load,
host views, the CPU wait policy).
"""
