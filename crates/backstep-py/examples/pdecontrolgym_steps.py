"""Steps per second of PDEControlGym's traffic environment (``TrafficPDE1D``, outlet control,
with the outlet backstepping of its tutorial notebook) beside backstep's
``backstep/TrafficARZ-v0`` under ``backstepping_action()``: the single environment at 51 and
200 cells and the native vector environment (K = 64) at 51 and 200 cells; best of three, 960
steps each (one 240 s episode), all in this one process.

PDEControlGym is not a dependency: ``--checkout`` names a checkout (or an export) of
github.com/lukebhan/PDEControlGym. Its ``pde_control_gym/__init__.py`` does not parse (a
missing parenthesis in a ``register`` call), so the package's ``__init__`` files are bypassed:
the module files of the traffic environment, its base class and its rewards are loaded
directly from the checkout, and the controller ``bcksController`` is taken from the notebook
``examples/TrafficPDE1D/Backstepping control.ipynb`` at run time (its ``np.trapz`` is numpy's
``trapezoid``, the name numpy 2.4 keeps). Its reset does not rewind the step counter (a
second episode would run no PDE steps), so every measurement starts from a fresh
environment; an episode that its convergence test ends early is reset and the counter
rewound, so the 960 steps are all PDE steps.

    python crates/backstep-py/examples/pdecontrolgym_steps.py --checkout PATH [--steps 960] [--k 64]
"""

import argparse
import contextlib
import importlib.util
import io
import json
import os
import sys
import time
import types
from pathlib import Path

import numpy as np

import backstep.gym as bgym
import gymnasium


def _module(root: Path, name: str):
    """The module ``name`` of the checkout, loaded from its file (packages as empty shells)."""
    parts = name.split(".")
    for i in range(1, len(parts)):
        package = ".".join(parts[:i])
        if package not in sys.modules:
            shell = types.ModuleType(package)
            shell.__path__ = [str(root.joinpath(*parts[:i]))]
            sys.modules[package] = shell
    path = root.joinpath(*parts).with_suffix(".py")
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def pdecontrolgym(root: Path):
    """TrafficPDE1D, TrafficARZReward and the notebook's bcksController from the checkout."""
    _module(root, "pde_control_gym.src.rewards.base_reward")
    reward = _module(root, "pde_control_gym.src.rewards.traffic_arz_reward").TrafficARZReward
    sys.modules["pde_control_gym.src.rewards"].BaseReward = sys.modules["pde_control_gym.src.rewards.base_reward"].BaseReward
    _module(root, "pde_control_gym.src.environments1d.base_env_1d")
    env = _module(root, "pde_control_gym.src.environments1d.traffic_arz_env").TrafficPDE1D
    notebook = json.loads((root / "examples" / "TrafficPDE1D" / "Backstepping control.ipynb").read_text())
    cell = next("".join(c["source"]) for c in notebook["cells"] if "def bcksController" in "".join(c["source"]))
    np_with_trapz = types.ModuleType("numpy")
    np_with_trapz.__dict__.update(np.__dict__)
    np_with_trapz.trapz = np.trapezoid
    namespace = {"np": np_with_trapz}
    exec(compile(cell, "Backstepping control.ipynb", "exec"), namespace)
    return env, reward, namespace["bcksController"]


def theirs(env_cls, reward_cls, controller, steps):
    params = dict(T=240, dt=0.25, X=500, dx=10, reward_class=reward_cls(), simulation_type="outlet",
                  v_steady=10, ro_steady=0.12, v_max=40, ro_max=0.16, tau=60, control_freq=1)
    with contextlib.redirect_stdout(io.StringIO()):  # it prints its case and equilibrium
        env = env_cls(**params)
    obs, _ = env.reset()
    start = time.perf_counter()
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(np.atleast_1d(controller(env, obs)))
        if terminated or truncated:
            obs, _ = env.reset()
            env.time_index = 0
    return steps / (time.perf_counter() - start)


def single(cells, steps, policy="backstepping_action"):
    env = gymnasium.make("backstep/TrafficARZ-v0", cells=cells).unwrapped
    env.reset(seed=0)
    act = getattr(env, policy)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(act())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector(cells, k, steps):
    envs = bgym.make_vec("backstep/TrafficARZ-v0", num_envs=k, cells=cells, copy=False)
    envs.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        envs.step(envs.backstepping_action())
    return k * steps / (time.perf_counter() - start)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkout", type=Path, required=True, help="a checkout of PDEControlGym")
    p.add_argument("--steps", type=int, default=960)
    p.add_argument("--k", type=int, default=64, help="sub-environments of the vector environment")
    args = p.parse_args()
    env_cls, reward_cls, controller = pdecontrolgym(args.checkout.resolve())
    load = os.getloadavg()[0]
    best = lambda f: max(f() for _ in range(3))  # noqa: E731
    base = best(lambda: theirs(env_cls, reward_cls, controller, args.steps))
    rows = [("PDEControlGym `TrafficPDE1D` (51 nodes, Lax–Wendroff), its outlet backstepping", base)]
    for cells in (51, 200):
        rows.append((f"backstep `TrafficARZ-v0`, {cells} cells, single env, `backstepping_action()`", best(lambda: single(cells, args.steps))))
    rows.append(("backstep `TrafficARZ-v0`, 200 cells, single env, `open_loop_action()`",
                 best(lambda: single(200, args.steps, "open_loop_action"))))
    for cells in (51, 200):
        rows.append((f"backstep `make_vec`, K = {args.k}, {cells} cells, batched `backstepping_action()`",
                     best(lambda: vector(cells, args.k, args.steps))))
    print(f"sub-environment steps/s, best of 3, {args.steps} steps each "
          f"(load average {load:.1f} at the start, {os.getloadavg()[0]:.1f} at the end)\n")
    print("| environment | steps/s | × PDEControlGym |")
    print("|---|---|---|")
    for name, rate in rows:
        print(f"| {name} | {rate:,.0f} | {rate / base:.2f} |")


if __name__ == "__main__":
    main()
