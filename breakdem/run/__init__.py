"""A headless run of a scene: building the simulation, the run loop, checkpoints.
"""
