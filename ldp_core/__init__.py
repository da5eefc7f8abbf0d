"""LDP core: the FZJ skeleton, BVH I/O, the skeleton ↔ inverted-pendulum mapping,
the pendulum physics, metrics and the data loader. Pure numpy (no bpy, no torch)."""

__version__ = "0.1.0"
