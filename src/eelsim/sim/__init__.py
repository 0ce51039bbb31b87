"""Layer 5, the head-state integration (docs/model.md §14): the state layout, the run options, the
result type and the reference integrators (RK4 and scipy's adaptive methods).

Imports the layers below only; :func:`eelsim.simulate` (in :mod:`eelsim.api`) chooses between this
reference and the compiled fast path.
"""
