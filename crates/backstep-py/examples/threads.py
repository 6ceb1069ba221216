"""100 seeded closed-loop runs (adaptive, numerical gains, true m drawn from the seeded box
|m_i| ≤ 2, T = 10) on 1 and on 2 threads; backstep releases the GIL, so the threads run in
parallel on a machine with free cores.

    python crates/backstep-py/examples/threads.py [--runs 100] [--n 50] [--threads 1,2]
"""

import argparse
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import backstep


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--n", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", default="1,2")
    args = p.parse_args()
    ms = np.random.default_rng(args.seed).uniform(-2, 2, size=(args.runs, 4))

    def run(m):
        return backstep.simulate("adaptive", m=list(m), n=args.n, snapshots=0)["final_norm"]

    run(ms[0])  # warm-up
    results = {}
    for threads in [int(t) for t in args.threads.split(",")]:
        start, cpu = time.perf_counter(), time.process_time()
        with ThreadPoolExecutor(threads) as pool:
            finals = list(pool.map(run, ms))
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        results[threads] = finals
        print(f"{threads} thread(s): {args.runs} runs in {wall:.2f} s wall, {cpu:.2f} s CPU "
              f"({cpu / wall:.2f} cores busy), median final ‖ψ‖+‖φ‖ {np.median(finals):.2e}")
    first = next(iter(results.values()))
    assert all(r == first for r in results.values()), "runs differ between thread counts"
    print(f"same final norms on every thread count; {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
