"""The traffic environment's baselines over seeded episodes: mean and spread of the episode
return (the sum of -(||rho - rho*||/rho* + ||v - v*||/v*) over 960 steps of 0.25 s) and the
deviation at T, as a Markdown table. The episodes run together in the native vector
environment, episode k in sub-environment k with seed k (the same bits as one
TrafficARZEnv reset with seed k).

    python crates/backstep-py/examples/traffic_baselines.py [--episodes 10] [--sensor-noise 0.0] [--cells 200]
"""

import argparse
import time

import numpy as np

import backstep.gym as bgym

POLICIES = ("open_loop_action", "backstepping_action", "output_feedback_action")


def episodes(envs, policy: str, seeds):
    """The return and the deviation at the last step of each sub-environment's first episode."""
    envs.reset(seed=list(seeds))
    k = envs.num_envs
    ret, dev = np.zeros(k), np.full(k, np.nan)
    running = np.ones(k, dtype=bool)
    while running.any():
        _, r, term, trunc, info = envs.step(getattr(envs, policy)())
        ret[running] += r[running]
        ended = running & (term | trunc)
        dev[ended] = info["deviation"][ended]
        running &= ~ended
    return ret, dev


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--sensor-noise", type=float, default=0.0)
    p.add_argument("--cells", type=int, default=200, help="the road's finite volumes")
    args = p.parse_args()
    envs = bgym.make_vec(
        "backstep/TrafficARZ-v0", num_envs=args.episodes, random_amplitude=(0.05, 0.15),
        sensor_noise=args.sensor_noise, cells=args.cells,
    )
    print(f"{args.episodes} episodes, seeds 0..{args.episodes - 1}, amplitude ~ U(0.05, 0.15), "
          f"sensor noise {args.sensor_noise}, {args.cells} cells\n")
    print("| baseline | return (mean ± sd) | deviation at T (median) |")
    print("|---|---|---|")
    start = time.perf_counter()
    for policy in POLICIES:
        ret, dev = episodes(envs, policy, range(args.episodes))
        name = policy.removesuffix("_action").replace("_", " ")
        print(f"| {name} | {ret.mean():.2f} ± {ret.std():.2f} | {np.median(dev):.2e} |", flush=True)
    print(f"\n{3 * args.episodes} episodes in {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
