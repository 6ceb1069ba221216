"""backstep.scale.rollouts on 1 and 2 local Ray workers: seeded traffic episodes under
backstepping, run in one native vector environment per worker (the baseline named) and
episode by episode in a single environment per worker (the same baseline as a function), the
wall time of each and a check that all four give the same rows.

    python crates/backstep-py/examples/rollouts_ray.py [--episodes 100] [--cells 200]
"""

import argparse
import os
import time

import ray

from backstep import scale


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--cells", type=int, default=200, help="the road's finite volumes")
    args = p.parse_args()
    kwargs = {"cells": args.cells, "random_amplitude": (0.05, 0.15)}
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)

    def one_by_one(env, obs):
        return env.backstepping_action()

    steps = args.episodes * 960
    print(f"{args.episodes} episodes of backstep/TrafficARZ-v0 ({args.cells} cells, 960 steps each), backstepping\n")
    print("| workers | runner | wall time | sub-environment steps/s |")
    print("|---|---|---|---|")
    rows = []
    for workers in (1, 2):
        for name, policy in (("episode by episode (function policy)", one_by_one), ("vector env per worker (named baseline)", "backstepping_action")):
            start = time.perf_counter()
            rows.append(scale.rollouts("backstep/TrafficARZ-v0", policy, episodes=args.episodes, seed=0, env_kwargs=kwargs, workers=workers))
            wall = time.perf_counter() - start
            print(f"| {workers} | {name} | {wall:.1f} s | {steps / wall:,.0f} |", flush=True)
    assert all(r == rows[0] for r in rows), "the four rollouts differ"
    print("\nthe four rollouts give the same rows (seed, return, steps); "
          f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
