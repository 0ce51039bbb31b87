"""Packing for the compiled engine: a model, a motion law or a controller as plain arrays and records.

Nothing here needs numba. :mod:`.model` packs an :class:`~eelsim.EelModel` into one float buffer
and one int header with named slots (the layout the kernels read).
"""
