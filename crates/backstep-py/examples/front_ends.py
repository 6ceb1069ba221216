"""Python does what the command line does, with its numbers: a varying plant's kernels and
closed loop, observer gains and a family data set, each compared with the `backstep`
binary's output (every key, timings aside, exactly equal).

    pip install ./crates/backstep-py
    python crates/backstep-py/examples/front_ends.py [--cli target/release/backstep]
"""

import argparse
import json
import pathlib
import shutil
import subprocess
import tempfile

import numpy as np

import backstep

ROOT = pathlib.Path(__file__).resolve().parents[3]
VARYING = ROOT / "experiments" / "varying.toml"


def same(py, cli):
    """Whether every non-timing key of the command line's JSON equals Python's value."""
    for key, want in cli.items():
        if "seconds" in key or key in ("model", "config"):
            continue
        got = py[key]
        if isinstance(want, dict):
            if not same(got, want):
                return False
        elif isinstance(want, list) and want and isinstance(want[0], (int, float)):
            if not np.array_equal(np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)):
                return False
        elif got != want:
            return False
    return True


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", default=shutil.which("backstep") or str(ROOT / "target" / "release" / "backstep"))
    args = ap.parse_args()
    cli = lambda *a: subprocess.run([args.cli, *a], capture_output=True, text=True, check=True).stdout

    k = backstep.kernels(config=VARYING)
    print("varying kernels         equal:", same(k, json.loads(cli("kernel", "--config", str(VARYING)))))

    for sensor in ("anti-collocated", "collocated"):
        p = backstep.observer_gains(sensor=sensor, config=VARYING)
        ref = json.loads(cli("kernel", "--config", str(VARYING), "--observer", sensor))
        print(f"observer gains {sensor:16s} equal:", same(p, ref))

    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp)
        r = backstep.simulate("adaptive", VARYING)
        cli("simulate", "--config", str(VARYING), "--controller", "adaptive", "--out", str(out / "run"))
        ref = json.loads((out / "run" / "summary.json").read_text())
        print("varying adaptive run    equal:", same(r, ref), f"(final norm {r['final_norm']:.3e})")

        backstep.dataset(samples=20, n=20, m_bar=2.0, config=VARYING, out=out / "py.safetensors")
        cli("dataset", "--samples", "20", "--n", "20", "--m-bar", "2", "--config", str(VARYING),
            "--out", str(out / "cli.safetensors"))
        print("family data set   byte-equal:", (out / "py.safetensors").read_bytes() == (out / "cli.safetensors").read_bytes())


if __name__ == "__main__":
    main()
