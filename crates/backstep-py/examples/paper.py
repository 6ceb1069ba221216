"""The paper's run from Python: adaptive control with the trained operator's gains
(lam = mu = q = 1, m = (0.4, 0.6, 1, 0.8), N = 50, dt = 0.005, T = 10), its figures with
matplotlib, and the wall time of the same run through the command line beside it.

    pip install ./crates/backstep-py matplotlib
    python crates/backstep-py/examples/paper.py [--out out/paper-py] [--cli target/release/backstep]
"""

import argparse
import pathlib
import shutil
import subprocess
import tempfile
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import backstep  # noqa: E402


def figures(r, out):
    """Norm, control, estimates and the psi, phi heat maps of the first 3 time units."""
    out.mkdir(parents=True, exist_ok=True)
    t = r["t"]
    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    ax[0].semilogy(t, r["norm"])
    ax[0].set(xlabel="t", title="‖ψ‖ + ‖φ‖")
    ax[1].plot(t, r["u"])
    ax[1].set(xlabel="t", title="U(t)")
    for i in range(4):
        line, = ax[2].plot(t, r["m_hat"][:, i], label=f"m̂{i + 1}")
        ax[2].axhline(r["m_true"][i], ls="--", color=line.get_color())
    ax[2].set(xlabel="t", title="m̂(t), true m dashed")
    ax[2].legend()
    fig.tight_layout()
    fig.savefig(out / "norm_control_m_hat.png", dpi=120)
    fig, ax = plt.subplots(1, 2, figsize=(12, 4))
    shown = r["snapshot_t"] <= 3.0
    for a, key in zip(ax, ("psi", "phi")):
        im = a.pcolormesh(r["x"], r["snapshot_t"][shown], r[key][shown], shading="auto")
        a.set(xlabel="x", ylabel="t", title=f"{key}(x, t)")
        fig.colorbar(im, ax=a)
    fig.tight_layout()
    fig.savefig(out / "psi_phi.png", dpi=120)
    plt.close("all")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="out/paper-py", type=pathlib.Path)
    p.add_argument("--cli", default=shutil.which("backstep") or "target/release/backstep")
    p.add_argument("--repeat", type=int, default=5, help="runs of each, the best counts")
    args = p.parse_args()

    py, best = [], None
    for _ in range(args.repeat):
        start = time.perf_counter()
        r = backstep.simulate("adaptive-neural", "experiments/paper.toml", snapshots=600)
        py.append(time.perf_counter() - start)
        if py[-1] == min(py):
            best = r
    r = best
    figures(r, args.out)
    print(f"final ‖ψ‖+‖φ‖ = {r['final_norm']:.3e}, m̂(T) = {np.round(r['m_hat_final'], 4)}, "
          f"kernel error (time-averaged mean) {r['kernel_error_mean']:.3e}")
    print(f"Python: best of {args.repeat} {min(py):.3f} s (run {r['run_seconds']:.3f} s, "
          f"kernel-error evaluation {r['evaluation_seconds']:.3f} s)")
    if pathlib.Path(args.cli).exists():
        cli = []
        with tempfile.TemporaryDirectory() as d:
            cmd = [args.cli, "simulate", "--controller", "adaptive-neural", "--config",
                   "experiments/paper.toml", "--out", d]
            for _ in range(args.repeat):
                start = time.perf_counter()
                subprocess.run(cmd, check=True, capture_output=True)
                cli.append(time.perf_counter() - start)
        print(f"CLI:    best of {args.repeat} {min(cli):.3f} s (whole process, with summary.json "
              f"and trajectory.csv)")
    print(f"figures in {args.out}")


if __name__ == "__main__":
    main()
