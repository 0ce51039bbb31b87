"""The tail-speed check of Lighthill's tail term after a batch of swims (:func:`eelsim.sim.tail.check_tail_speed`).

A full batch records the body twists; a compact one only the head state, so the tail speed u is
rebuilt at the recorded samples from the head twist and the gait by the compiled
:func:`eelsim.fast.loops.prescribed.tail_speeds` (the loop's own gait and joint kernels, the twist recursion (3)).
"""

from __future__ import annotations

import numpy as np

from ..sim.state import I_ANGULAR_VELOCITY, I_VELOCITY
from ..sim.tail import check_tail_speed, has_tail_term, tail_backflow
from .loops.prescribed import tail_speeds
from .pack.laws import pack_law

__all__ = ["check_batch_tails", "check_tails", "tail_speed"]


def tail_speed(model, gait, time, head_twist):
    """u = V_T·x_n (N,) of the tail at ``time`` (N,), from the head twists (N, 6) of a swim under ``gait``."""
    ops, vals = pack_law(gait, model)
    u = np.empty(len(time))
    tail_speeds(ops, vals, np.ascontiguousarray(model.joint_offsets, dtype=float),
                np.ascontiguousarray(time, dtype=float), np.ascontiguousarray(head_twist, dtype=float), u)
    return u


def check_batch_tails(models, gaits, time, out, failed) -> bool:
    """One warning for a prescribed batch if the tail of a member with Lighthill's tail term moves tailwards.

    ``out`` are the batch's :class:`~eelsim.fast.loops.prescribed.Records` (body twists when recorded);
    ``failed`` (B,) members are skipped. The warning names the worst member.
    """
    def speed(b):
        if out.body_twists.shape[1] == len(time):
            return out.body_twists[b, :, -1, 0]
        return tail_speed(models[b], gaits[b], time, out.state[b, :, I_VELOCITY:I_ANGULAR_VELOCITY + 3])

    return check_tails(models, time, speed, failed, stacklevel=5)


def check_tails(models, time, speed, failed, stacklevel=4) -> bool:
    """One warning for a batch if the tail of a member with Lighthill's tail term moves tailwards:
    ``speed(b)`` the tail's u (N,) of member b at ``time``; ``failed`` (B,) members are skipped; the
    warning names the worst member."""
    worst, count = None, 0
    for b, m in enumerate(models):
        if failed[b] or not has_tail_term(m):
            continue
        u = speed(b)
        found = tail_backflow(time, u)
        if found is not None:
            count += 1
            if worst is None or found[0] > worst[2][0]:
                worst = (b, u, found)
    if worst is None:
        return False
    b = worst[0]
    return check_tail_speed(models[b], time, worst[1], who=f"member {b} ({count} of {len(models)} members)",
                            stacklevel=stacklevel)
