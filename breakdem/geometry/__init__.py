"""Wall geometry in numpy: triangle meshes (loading, validation, topology) and
point/sphere–triangle geometry.  No Taichi.
"""
