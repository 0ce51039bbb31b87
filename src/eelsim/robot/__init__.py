"""Layer 2, the robot: body shapes and their slice integrals, the immutable model, the paper's preset,
the prescribed motion laws (gait: the travelling wave; manoeuvres: turns, dives, rolls,
sequences) and the workspace check of a gait.

Imports the layers below (core, mechanism, fluid) only.
"""
