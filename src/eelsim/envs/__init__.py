"""Reinforcement-learning environments (needs the ``gym`` extra: ``pip install "eelsim[gym]"``).

:class:`EelSwimEnv` — the eel swimming under an agent's joint torques or CPG drive — registered in
Gymnasium as ``"eelsim/EelSwim-v1"`` by ``import eelsim`` (:mod:`eelsim.gym_registration`: without
importing Gymnasium, which is optional) and on import of this package::

    import eelsim, gymnasium
    env = gymnasium.make("eelsim/EelSwim-v1", action="cpg")

Imports errors, core, robot, dynamics, control, sim, api, io (its saved episodes) and viz (its frames) only.
"""

from __future__ import annotations

from ..gym_registration import ENV_ID, register
from .swim import ACTIONS, CPG_HIGH, CPG_INPUTS, CPG_LOW, EelSwimEnv

__all__ = ["ACTIONS", "CPG_HIGH", "CPG_INPUTS", "CPG_LOW", "ENV_ID", "EelSwimEnv"]

register()
