"""The compiled kernels, one module per block of the paper's algorithm.

Each kernel's docstring names its reference twin (in :mod:`eelsim.dynamics`, :mod:`eelsim.fluid`,
:mod:`eelsim.mechanism`, :mod:`eelsim.robot`, :mod:`eelsim.control`) and the equations it computes;
tests tie the two call by call.
"""
