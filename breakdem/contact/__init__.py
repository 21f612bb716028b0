"""Contact mechanics in numpy: the Hertz–Mindlin laws (oracles of the kernels), analytical
references, restitution and damping, time-step criteria.  No Taichi.
"""
