"""Plausibility bounds of the robot, gait and fluid parameters, shared by the API and the config.

Each bound is far beyond any eel-like robot, yet small enough that no product the model forms
(masses ∝ ρℓ³, inertias ∝ ρℓ⁵, the wave envelope A e^{αs}, ω² = (2π/T)²) can overflow, so an
absurd value is refused by name instead of surfacing as an overflow, a NaN or a MemoryError deep
inside. :data:`REASONS` says why each bound is where it is (the config schema and docs show it).
"""

from __future__ import annotations

import math

__all__ = ["MAX_LENGTH", "MAX_DENSITY", "MAX_ANGLE", "MAX_ALPHA", "MAX_PHASE", "MAX_WAVELENGTH", "MIN_PERIOD",
           "MAX_TIME", "MAX_COEFFICIENT", "MAX_ROTOR_INERTIA", "MAX_FRICTION", "MAX_TOLERANCE", "REASONS",
           "envelope_exceeded"]

MAX_LENGTH = 100.0  # [m] a body, section semi-axis, nose cap, rod, crank or leg point coordinate
MAX_DENSITY = 1e5  # [kg/m³] body and fluid density
MAX_ANGLE = 2 * math.pi  # [rad] the backbone tangent angle's wave envelope; a sampled joint angle
MAX_ALPHA = 100.0  # [1/m] |α|, the amplitude growth rate of the travelling wave
MAX_PHASE = 1e3  # [rad] |phase| of the travelling wave
MAX_WAVELENGTH = 1e6  # [m] λ
MIN_PERIOD = 1e-3  # [s] T
MAX_TIME = 1e6  # [s] period T and ramp time t_f
MAX_COEFFICIENT = 1e3  # [-] the strip model's drag and added-mass coefficients C1…C7
MAX_ROTOR_INERTIA = 1e3  # [kg m²] I_a of a motor
MAX_FRICTION = 1e6  # [N m s, N m] F_v and F_s of a motor
MAX_TOLERANCE = 1.0  # [-] rtol and atol of the adaptive integrators

REASONS = {
    "length": "a body or leg longer than 100 m is no eel robot; a blue whale is 30 m",
    "density": "10⁵ kg/m³ is 4 times the densest element, osmium at 22 590 kg/m³",
    "angle": "the backbone tangent angle cannot swing more than a full turn either way",
    "joint_angle": "a joint that turns more than a full turn either way is no gait",
    "alpha": "an amplitude that grows e-fold every centimetre is no wave",
    "phase": "a phase counts modulo 2π; beyond ±1000 rad rounding eats the sine's argument",
    "wavelength": "a wavelength above 1000 km is a uniform bend of any body",
    "period": "a period under 1 ms or over 10⁶ s = 11.6 days is no swimming gait",
    "time": "a ramp longer than 10⁶ s = 11.6 days never reaches the wave",
    "coefficient": "drag and added-mass coefficients of a slender section are of order 1, section VI",
    "rotor_inertia": "10³ kg m² is a one-tonne flywheel of 1 m radius, not a servo rotor",
    "friction": "10⁶ N m is the torque of a ship's propeller shaft",
    "tolerance": "a tolerance above 1 accepts any step",
}


def envelope_exceeded(amplitude: float, alpha: float, s: float) -> float | None:
    """The envelope |A| e^{αs} of the wave at abscissa ``s`` ≥ 0 when it exceeds :data:`MAX_ANGLE`, else None.

    Computed in logarithms, so a huge α·s gives a (possibly infinite) value instead of an overflow.
    """
    if amplitude == 0.0 or alpha * s <= 0.0:
        return None  # the envelope is largest at s = 0, where it is |A| ≤ MAX_ANGLE
    log_env = math.log(abs(amplitude)) + alpha * s
    if log_env <= math.log(MAX_ANGLE) * (1 + 1e-12):
        return None
    return math.exp(log_env) if log_env < 709.0 else math.inf
