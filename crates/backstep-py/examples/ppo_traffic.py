"""PPO (stable-baselines3) trained on the native vector environment of the traffic road,
beside the baselines: over the same seeded evaluation episodes, the return and the deviation
at T of PPO, backstepping, output feedback and the open loop, as a Markdown table, with the
training's wall time and steps/s, and the learning curve (the mean return of the evaluation
episodes after each training chunk) as a figure.

Needs the extra ``pip install "backstep-pde[rl]"`` (stable-baselines3 and torch) and
matplotlib for the figure; not run by the tests.

    python crates/backstep-py/examples/ppo_traffic.py [--timesteps 500000] [--num-envs 16] [--cells 51]
        [--episodes 100] [--chunks 10] [--seed 0] [--figure docs/figures/ppo_traffic.png]

Training episodes draw amplitude ~ U(0.05, 0.15) from seeds 10_000 on; evaluation episodes
use seeds 0 .. episodes - 1, the same for every policy (each the same bits as
``gymnasium.make("backstep/TrafficARZ-v0", ...).reset(seed=k)``). PPO acts on the
observation normalised by running statistics (VecNormalize, frozen for evaluation), its
action in [-1, 1] scaled to the box [0.8, 1.2] q*; evaluation is deterministic (the mean
action).
"""

import argparse
import time
from typing import Any, List, Optional

import numpy as np

import backstep.gym as bgym

try:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnv, VecNormalize
except ImportError as e:  # pragma: no cover - the example's extra
    raise SystemExit('this example needs stable-baselines3: pip install "backstep-pde[rl]"') from e

ENV = "backstep/TrafficARZ-v0"
POLICIES = ("open_loop_action", "backstepping_action", "output_feedback_action")


class Adapter(VecEnv):
    """A backstep vector environment behind stable-baselines3's VecEnv: actions in [-1, 1]
    scaled to the box, and the same-step autoreset that stable-baselines3 expects (a
    sub-environment that ended is reset at once, its last observation in
    ``info["terminal_observation"]``)."""

    def __init__(self, envs: Any) -> None:
        import gymnasium

        self.envs = envs
        box = envs.single_action_space
        self.low, self.high = box.low, box.high
        unit = gymnasium.spaces.Box(-1.0, 1.0, shape=box.shape, dtype=np.float32)
        super().__init__(envs.num_envs, envs.single_observation_space, unit)
        self._seeds: Optional[List[int]] = None
        self._actions = None

    def seed(self, seed: Optional[int] = None) -> List[Optional[int]]:
        self._seeds = None if seed is None else [seed + i for i in range(self.num_envs)]
        return self._seeds or [None] * self.num_envs

    def reset(self) -> np.ndarray:
        obs, _ = self.envs.reset(seed=self._seeds)
        self._seeds = None
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
        self._actions = self.low + (a + 1.0) * 0.5 * (self.high - self.low)

    def step_wait(self):
        obs, reward, terminated, truncated, _ = self.envs.step(self._actions)
        done = terminated | truncated
        infos = [{} for _ in range(self.num_envs)]
        if done.any():
            for i in np.flatnonzero(done):
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            obs, _ = self.envs.reset(options={"reset_mask": done.copy()})
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.envs.close()

    def get_attr(self, name, indices=None):
        return [getattr(self.envs, name)] * self.num_envs

    def set_attr(self, name, value, indices=None):
        setattr(self.envs, name, value)

    def env_method(self, name, *args, indices=None, **kwargs):
        return [getattr(self.envs, name)(*args, **kwargs)] * self.num_envs

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * self.num_envs


def evaluate(envs: Any, act, episodes: int):
    """Each sub-environment's first episode from seed k: its return and its deviation at the end."""
    obs, _ = envs.reset(seed=list(range(episodes)))
    ret, dev = np.zeros(episodes), np.full(episodes, np.nan)
    running = np.ones(episodes, dtype=bool)
    while running.any():
        obs, r, term, trunc, info = envs.step(act(obs))
        ret[running] += r[running]
        ended = running & (term | trunc)
        dev[ended] = info["deviation"][ended]
        running &= ~ended
    return ret, dev


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, default=500_000)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--cells", type=int, default=51, help="the road's finite volumes")
    p.add_argument("--episodes", type=int, default=100, help="evaluation episodes")
    p.add_argument("--chunks", type=int, default=10, help="evaluations along the training (the learning curve)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--figure", default=None, help="where to write the learning curve (PNG)")
    p.add_argument("--torch-threads", type=int, default=1, help="torch's threads (the rest run the environment)")
    args = p.parse_args()
    torch.set_num_threads(args.torch_threads)
    kwargs = dict(cells=args.cells, random_amplitude=(0.05, 0.15))

    train = Adapter(bgym.make_vec(ENV, num_envs=args.num_envs, **kwargs))
    train.seed(10_000 + args.seed)
    train = VecNormalize(train, norm_obs=True, norm_reward=True, gamma=0.99)
    model = PPO("MlpPolicy", train, n_steps=256, batch_size=1024, learning_rate=3e-4, gamma=0.99,
                gae_lambda=0.95, ent_coef=0.0, seed=args.seed, verbose=0, device="cpu")
    box = bgym.make_vec(ENV, num_envs=1, **kwargs).single_action_space
    lo, hi = box.low, box.high
    evals = bgym.make_vec(ENV, num_envs=args.episodes, **kwargs)

    def ppo(obs):
        a, _ = model.predict(train.normalize_obs(obs), deterministic=True)
        return lo + (np.clip(a, -1.0, 1.0) + 1.0) * 0.5 * (hi - lo)

    curve, trained, wall = [], 0, 0.0
    chunk = args.timesteps // args.chunks
    for _ in range(args.chunks):
        start = time.perf_counter()
        model.learn(total_timesteps=chunk, reset_num_timesteps=False)
        wall += time.perf_counter() - start
        trained = model.num_timesteps
        train.training = False
        ret, _ = evaluate(evals, ppo, args.episodes)
        train.training = True
        curve.append((trained, ret.mean(), ret.std()))
        print(f"after {trained:,} steps ({wall:.0f} s): PPO return {ret.mean():.2f} ± {ret.std():.2f}", flush=True)

    train.training = False
    print(f"\n{args.episodes} evaluation episodes, seeds 0..{args.episodes - 1}, amplitude ~ U(0.05, 0.15), "
          f"{args.cells} cells; PPO trained {trained:,} steps in {wall:.0f} s ({trained / wall:,.0f} steps/s, "
          f"{args.num_envs} sub-environments)\n")
    print("| policy | return (mean ± sd) | deviation at T (median) |")
    print("|---|---|---|")
    ret, dev = evaluate(evals, ppo, args.episodes)
    print(f"| PPO | {ret.mean():.2f} ± {ret.std():.2f} | {np.median(dev):.2e} |")
    baselines = {}
    for policy in POLICIES:
        ret, dev = evaluate(evals, lambda obs: getattr(evals, policy)(), args.episodes)
        baselines[policy] = ret.mean()
        name = policy.removesuffix("_action").replace("_", " ")
        print(f"| {name} | {ret.mean():.2f} ± {ret.std():.2f} | {np.median(dev):.2e} |", flush=True)

    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        steps, mean, sd = (np.array(c) for c in zip(*curve))
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        ax.plot(steps, mean, "o-", label="PPO (deterministic)")
        ax.fill_between(steps, mean - sd, mean + sd, alpha=0.2)
        for (name, value), style in zip(baselines.items(), ("--", "-.", ":")):
            ax.axhline(value, linestyle=style, color="k", label=name.removesuffix("_action").replace("_", " "))
        ax.set_xlabel("training steps")
        ax.set_ylabel(f"mean return over {args.episodes} seeded episodes")
        ax.set_title(f"PPO on backstep/TrafficARZ-v0 ({args.cells} cells)")
        ax.legend(loc="center right")
        fig.tight_layout()
        fig.savefig(args.figure, dpi=120)
        print(f"\nlearning curve: {args.figure}")


if __name__ == "__main__":
    main()
