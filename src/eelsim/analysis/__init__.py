"""Layer 8, analysis of swims: energy and impulse bookkeeping, swim metrics, studies.

Imports the layers below (through :mod:`eelsim.api` for new swims); writes no files.
"""
