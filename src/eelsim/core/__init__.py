"""Layer 0, the core: spatial algebra, rotations and input validation.

Pure functions of arrays, with no knowledge of the robot. Everything else in eelsim may import from
here; nothing here imports from the rest of eelsim except :mod:`eelsim.errors`.
"""
