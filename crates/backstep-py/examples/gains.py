"""Numerical against operator gains from Python, training nothing: the relative L2 error of
the bundled operator's alpha(1, .), beta(1, .) and its kernels over seeded couplings from the
training box, and the time per call of each.

    pip install ./crates/backstep-py
    python crates/backstep-py/examples/gains.py [--samples 200] [--n 50]
"""

import argparse
import time

import numpy as np

import backstep


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=200)
    p.add_argument("--n", type=int, default=50)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()

    solver = backstep.KernelSolver(args.n)
    operator = backstep.NeuralOperator(n=args.n)
    m_bar = np.array(operator.info["m_bar"])
    ms = np.random.default_rng(args.seed).uniform(-m_bar, m_bar, size=(args.samples, 4))

    start = time.perf_counter()
    num_a, num_b = solver.gains_batch(ms)
    t_num = (time.perf_counter() - start) / args.samples
    start = time.perf_counter()
    op_a, op_b = operator.gains_batch(ms)
    t_op = (time.perf_counter() - start) / args.samples

    gain_err = np.array([[rel(op_a[s], num_a[s]), rel(op_b[s], num_b[s])] for s in range(len(ms))])
    tri_err = []
    for m in ms[: min(50, len(ms))]:
        (a, b), (ah, bh) = solver.kernels(m), operator.kernels(m)
        inside = ~np.isnan(a)
        tri_err.append([rel(ah[inside], a[inside]), rel(bh[inside], b[inside])])
    tri_err = np.array(tri_err)

    print(f"N = {args.n}, {args.samples} couplings m uniform in [-m̄, m̄]⁴ (seed {args.seed})")
    print("relative L2 error      median     p95")
    for name, e in (("alpha(1, .)", gain_err[:, 0]), ("beta(1, .)", gain_err[:, 1]),
                    ("alpha, triangle", tri_err[:, 0]), ("beta, triangle", tri_err[:, 1])):
        print(f"  {name:<18} {np.median(e):.3e}  {np.quantile(e, 0.95):.3e}")
    print(f"gains per call: solver {t_num * 1e6:.1f} µs, operator {t_op * 1e6:.1f} µs")
    worst = int(np.argmax(gain_err[:, 0]))
    print(f"worst alpha gain error at m = {np.round(ms[worst], 3)}: {gain_err[worst, 0]:.3e}")


if __name__ == "__main__":
    main()
