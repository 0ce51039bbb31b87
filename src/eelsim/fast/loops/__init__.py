"""The compiled loops: RK4 over a prescribed or a torque-driven swim, their samples, a batch."""
