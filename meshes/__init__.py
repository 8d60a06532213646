"""Wheelset geometry and meshing with gmsh (OCC kernel).

For now: the built-in solids used as defaults and in the verification tests
(:func:`meshes.primitives.cylinder`, :func:`meshes.primitives.tube`). The parametric wheelset and
CAD import come with the meshes issue.
"""
