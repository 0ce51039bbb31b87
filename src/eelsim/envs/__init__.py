"""Reinforcement-learning environments (needs the ``gym`` extra: ``pip install "eelsim[gym]"``).

:class:`EelSwimEnv` — the eel swimming under an agent's joint torques or CPG drive — registered in
Gymnasium as ``"eelsim/EelSwim-v0"`` on import::

    import gymnasium, eelsim.envs
    env = gymnasium.make("eelsim/EelSwim-v0", action="cpg")

``import eelsim`` does not import this package (Gymnasium is optional).

Imports errors, core, robot, control, sim and api only.
"""

from __future__ import annotations

import gymnasium

from .swim import ACTIONS, CPG_HIGH, CPG_INPUTS, CPG_LOW, EelSwimEnv

__all__ = ["ACTIONS", "CPG_HIGH", "CPG_INPUTS", "CPG_LOW", "ENV_ID", "EelSwimEnv"]

ENV_ID = "eelsim/EelSwim-v0"

if ENV_ID not in gymnasium.registry:  # importing again (or reloading) does not register twice
    gymnasium.register(id=ENV_ID, entry_point="eelsim.envs.swim:EelSwimEnv")
