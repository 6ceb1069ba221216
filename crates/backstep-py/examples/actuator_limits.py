"""Backstepping on the road and the channel through an actuator with real limits: the
environments' ``saturation`` (a bound on the outlet value's distance from its equilibrium,
in veh/h for the ramp meter and m^2/s for the gate) against their ``delay`` (s), and a few
``hold`` periods (a meter's cycle, a gate's update), over seeded episodes. Each cell is the
number of episodes that reach T (the rest leave the physical domain or choke the gate) and
the median relative deviation at T of those, as a Markdown table; the open loop's median is
the reference. The episodes run together in the native vector environment, episode k with
seed k.

    python crates/backstep-py/examples/actuator_limits.py [--episodes 10] [--plant road|channel|both]
"""

import argparse
import time

import numpy as np

import backstep.gym as bgym
from backstep import channel, traffic

PLANTS = {
    # id, q*, the unit's factor from the action's (veh/s -> veh/h; m^2/s), its name, delays (s), holds (s)
    "road": ("backstep/TrafficARZ-v0", traffic.Q_STAR, 3600.0, "veh/h", (0.0, 1.0, 5.0, 20.0), (10.0, 30.0)),
    "channel": ("backstep/ChannelSaintVenant-v0", channel.Q_STAR, 1.0, "m²/s", (0.0, 10.0, 60.0, 240.0), (60.0, 300.0)),
}
#: Saturations as fractions of q* (None: only the action box, +-20 %).
SATURATIONS = (None, 0.10, 0.05, 0.02)


def episodes(envs, policy: str, seeds):
    """Each sub-environment's first episode: its deviation at the end and whether it reached T."""
    envs.reset(seed=list(seeds))
    k = envs.num_envs
    dev, reached = np.full(k, np.nan), np.zeros(k, dtype=bool)
    running = np.ones(k, dtype=bool)
    while running.any():
        _, _, term, trunc, info = envs.step(getattr(envs, policy)())
        ended = running & (term | trunc)
        dev[ended] = info["deviation"][ended]
        reached[ended] = trunc[ended]
        running &= ~ended
    return dev, reached


def cell(dev, reached) -> str:
    median = f"{np.median(dev[reached]):.1e}" if reached.any() else "-"
    return f"{reached.sum()}/{len(reached)}, {median}"


def table(name: str, n: int) -> None:
    env_id, q_star, factor, unit, delays, holds = PLANTS[name]
    kw = dict(num_envs=n, random_amplitude=(0.05, 0.15))
    start = time.perf_counter()
    dev, reached = episodes(bgym.make_vec(env_id, **kw), "open_loop_action", range(n))
    print(f"\n{name} ({env_id}), q* = {q_star * factor:.4g} {unit}, {n} episodes (seeds 0..{n - 1}, "
          f"amplitude ~ U(0.05, 0.15)); open loop: {cell(dev, reached)}\n")
    print("| saturation | " + " | ".join(f"delay {d:g} s" for d in delays) + " |")
    print("|---|" + "---|" * len(delays))
    for s in SATURATIONS:
        row = []
        for d in delays:
            sat = None if s is None else s * q_star
            envs = bgym.make_vec(env_id, saturation=sat, delay=d, **kw)
            row.append(cell(*episodes(envs, "backstepping_action", range(n))))
        label = "box only (±20 %)" if s is None else f"±{s:.0%} ({s * q_star * factor:.3g} {unit})"
        print(f"| {label} | " + " | ".join(row) + " |", flush=True)
    for h in holds:
        envs = bgym.make_vec(env_id, hold=h, **kw)
        print(f"\nhold {h:g} s (no delay, box only): {cell(*episodes(envs, 'backstepping_action', range(n)))}", flush=True)
    print(f"\n({time.perf_counter() - start:.1f} s)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--plant", choices=("road", "channel", "both"), default="both")
    args = p.parse_args()
    for name in PLANTS:
        if args.plant in (name, "both"):
            table(name, args.episodes)


if __name__ == "__main__":
    main()
