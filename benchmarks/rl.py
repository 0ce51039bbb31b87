"""The RL environment's speed against Gymnasium's own MuJoCo swimmer, in the same run (issue 24).

    python benchmarks/rl.py                 # 10 s of stepping per env
    python benchmarks/rl.py --seconds 3

Each env is stepped with random uniform actions (its action space's ``sample``, seeded) for ``--seconds`` of
wall time, resetting at the end of each episode, as an RL rollout does; its speed is steps per wall second and
simulated seconds per wall second (steps × the env's time per step: ``Swimmer-v5``'s ``dt`` = 0.04 s, eelsim's
``control_period`` = 0.1 s). Gymnasium's ``Swimmer-v5`` is timed as Gymnasium runs it (``gymnasium.make``, its
default wrappers, no rendering). Ratios are eelsim's simulated s per s over Swimmer-v5's. Needs the extra
``bench`` (Gymnasium's MuJoCo envs). Writes benchmarks/results/rl.json (``record.write``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import record  # noqa: E402


def rollout(env, seconds, seed=0):
    """(steps per wall second, episodes ended) of random actions for ``seconds`` of wall time."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(3):  # warm: the compiled code loaded, the first episode started
        env.step(env.action_space.sample())
    env.reset(seed=seed)
    steps = ends = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        steps += 1
        if terminated or truncated:
            ends += 1
            env.reset()
    return steps / (time.perf_counter() - t0), ends


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args(argv)
    import gymnasium as gym

    import eelsim  # noqa: F401 (registers eelsim/EelSwim-v1)

    swimmer = gym.make("Swimmer-v5")
    rate, _ = rollout(swimmer, args.seconds)
    base = rate * swimmer.unwrapped.dt
    rows = [record.row("Swimmer-v5 (MuJoCo)", base, "sim s/s", 1.0, f"{rate:.0f} steps/s × {swimmer.unwrapped.dt} s")]
    print(f"Swimmer-v5: {rate:.0f} steps/s = {base:.1f} simulated s per s")
    for mode, limit in (("torques", 1.0), ("pd", 5.0), ("cpg", 5.0)):
        env = gym.make("eelsim/EelSwim-v1", action=mode, torque_limit=limit)
        rate, ends = rollout(env, args.seconds)
        sim = rate * env.unwrapped.control_period
        print(f"EelSwim-v1 {mode:8s} (torque_limit {limit:g}): {rate:.0f} steps/s = {sim:.1f} simulated s per s, "
              f"{sim / base:.2f} × Swimmer-v5; {ends} episodes ended")
        rows.append(record.row(f"EelSwim-v1 \"{mode}\"", sim, "sim s/s", sim / base,
                               f"{rate:.0f} steps/s × 0.1 s, torque_limit {limit:g}; ratio to Swimmer-v5"))
    record.write("rl", "The RL environment against Gymnasium's Swimmer-v5 (one env, one process)", rows,
                 extra={"seconds": args.seconds})


if __name__ == "__main__":
    main()
