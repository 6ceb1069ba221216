"""Sub-environment steps per second of the single environments, Gymnasium's SyncVectorEnv of
them and the native vector environments (K = 1, 8, 64), for backstep/TrafficARZ-v0 and
backstep/Hyperbolic2x2-v0; best of three, all in this one process. The action is held
constant (the equilibrium outflow q* on the road, U = 0 on the 2x2 plant); an ended episode
is reset (autoreset in the vector environments), its reset counted in the time.

    python crates/backstep-py/examples/vector_steps.py [--steps 960] [--ks 1,8,64] [--cells 200]

The rayon pool's size (RAYON_NUM_THREADS, default: the cores) sets the vector environments'
threads.
"""

import argparse
import os
import time

import gymnasium
import numpy as np

import backstep.gym as bgym
from backstep.traffic import Q_STAR


def single_rate(env_id, kwargs, action, steps):
    env = gymnasium.make(env_id, **kwargs)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector_rate(envs, action, steps):
    k = envs.num_envs
    actions = np.repeat(action[None, :], k, axis=0)
    envs.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        envs.step(actions)
    return k * steps / (time.perf_counter() - start)


def best(f, repeats=3):
    return max(f() for _ in range(repeats))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=960, help="steps per measurement (960: one 240 s road episode)")
    p.add_argument("--ks", default="1,8,64")
    p.add_argument("--cells", type=int, default=200, help="the road's finite volumes")
    p.add_argument("--n", type=int, default=50, help="the 2x2 plant's intervals")
    args = p.parse_args()
    ks = [int(k) for k in args.ks.split(",")]
    cases = [
        ("backstep/TrafficARZ-v0", dict(cells=args.cells), np.array([Q_STAR]), f"{args.cells} cells"),
        ("backstep/Hyperbolic2x2-v0", dict(n=args.n), np.array([0.0]), f"N = {args.n}"),
    ]
    threads = os.environ.get("RAYON_NUM_THREADS", f"{os.cpu_count()} (cores)")
    print(f"sub-environment steps/s, best of 3, {args.steps} steps each; rayon threads: {threads}")
    print(f"| environment | runner | steps/s | vs single |")
    print(f"|---|---|---|---|")
    for env_id, kwargs, action, what in cases:
        base = best(lambda: single_rate(env_id, kwargs, action, args.steps))
        print(f"| {env_id} ({what}) | single env | {base:,.0f} | 1.00 |")
        sync = gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make(env_id, **kwargs) for _ in range(8)])
        rate = best(lambda: vector_rate(sync, action, args.steps))
        print(f"| {env_id} ({what}) | SyncVectorEnv, K = 8 | {rate:,.0f} | {rate / base:.2f} |")
        for k in ks:
            envs = bgym.make_vec(env_id, num_envs=k, copy=False, **kwargs)
            rate = best(lambda: vector_rate(envs, action, args.steps))
            print(f"| {env_id} ({what}) | make_vec, K = {k} | {rate:,.0f} | {rate / base:.2f} |", flush=True)


if __name__ == "__main__":
    main()
