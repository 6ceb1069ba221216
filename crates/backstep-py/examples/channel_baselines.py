"""The channel environment's baselines over seeded episodes: mean and spread of the episode
return (the sum of -(||H - H*||/H* + ||Q - q||/q) over 9600 steps of 0.25 s, a choked gate
charged its deviation until T), how many episodes reach T and the deviation at the end
(median over those that reach T), as a Markdown table. The episodes run together in the
native vector environment, episode k in sub-environment k with seed k (the same bits as one
ChannelSaintVenantEnv reset with seed k).

    python crates/backstep-py/examples/channel_baselines.py [--episodes 100] [--low 0.05] [--high 0.15] [--cells 200]
"""

import argparse
import time

import numpy as np

import backstep.gym as bgym

POLICIES = ("open_loop_action", "backstepping_action", "output_feedback_action")


def episodes(envs, policy: str, seeds):
    """Each sub-environment's first episode: its return, its deviation at the last step and
    whether it reached T (truncated) rather than choking the gate (terminated)."""
    envs.reset(seed=list(seeds))
    k = envs.num_envs
    ret, dev, reached = np.zeros(k), np.full(k, np.nan), np.zeros(k, dtype=bool)
    running = np.ones(k, dtype=bool)
    while running.any():
        _, r, term, trunc, info = envs.step(getattr(envs, policy)())
        ret[running] += r[running]
        ended = running & (term | trunc)
        dev[ended] = info["deviation"][ended]
        reached[ended] = trunc[ended]
        running &= ~ended
    return ret, dev, reached


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--low", type=float, default=0.05, help="the initial wave's amplitude ~ U(low, high)")
    p.add_argument("--high", type=float, default=0.15)
    p.add_argument("--cells", type=int, default=200, help="the reach's finite volumes")
    args = p.parse_args()
    envs = bgym.make_vec(
        "backstep/ChannelSaintVenant-v0", num_envs=args.episodes, random_amplitude=(args.low, args.high), cells=args.cells
    )
    print(f"{args.episodes} episodes, seeds 0..{args.episodes - 1}, amplitude ~ U({args.low}, {args.high}), {args.cells} cells\n")
    print("| baseline | return (mean ± sd) | episodes reaching T | deviation at T (median of those) |")
    print("|---|---|---|---|")
    start = time.perf_counter()
    for policy in POLICIES:
        ret, dev, reached = episodes(envs, policy, range(args.episodes))
        name = policy.removesuffix("_action").replace("_", " ")
        median = f"{np.median(dev[reached]):.2e}" if reached.any() else "-"
        print(f"| {name} | {ret.mean():.1f} ± {ret.std():.1f} | {reached.sum()} / {args.episodes} | {median} |", flush=True)
    print(f"\n{3 * args.episodes} episodes in {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
