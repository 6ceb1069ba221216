"""Native vector environments: K plants behind Gymnasium's :class:`gymnasium.vector.VectorEnv`
API, advanced by one Rust call per :meth:`step` (in parallel on the rayon pool, whose size
``RAYON_NUM_THREADS`` sets, the GIL released), their observations written into one
preallocated (K, ...) array.

Each sub-environment is the single environment of the same id and arguments, bit for bit:
``reset(seed=[s0, s1, ...])`` seeds sub-environment i as ``gymnasium.make(id, ...).reset(seed=s_i)``
would, ``reset(seed=s)`` seeds them with s, s + 1, ..., s + K - 1 and ``reset()`` from fresh
entropy, as Gymnasium's vector environments do. The autoreset mode is Gymnasium's default,
:attr:`gymnasium.vector.AutoresetMode.NEXT_STEP`: the step after a sub-environment terminates or
truncates resets it (unseeded, its generator going on), returns its first observation with
reward 0 and neither flag, and ignores its action. ``info`` holds an array per key with a
boolean mask ``"_key"`` of the sub-environments that set it, as Gymnasium's ``SyncVectorEnv``
builds it.

    import gymnasium as gym
    import backstep.gym
    envs = backstep.gym.make_vec("backstep/TrafficARZ-v0", num_envs=64)
    envs = gym.make_vec("backstep/TrafficARZ-v0", num_envs=64, vectorization_mode="vector_entry_point")
"""

import copy
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from backstep import _env
from backstep._backstep import EpisodeBatch, PlantBatch, backstepping_u
from backstep.gym import BacksteppingPolicy, HyperbolicEnv
from backstep.channel import ChannelSaintVenantEnv
from backstep.traffic import TrafficARZEnv

Seeds = Union[None, int, Sequence[Optional[int]]]


def _actuate(actuator: _env.Actuator, command: np.ndarray, stepped: np.ndarray) -> Tuple[np.ndarray, Dict[str, np.ndarray]]:
    """What reaches the plants of the ``stepped`` rows through the actuator (the command itself
    where it is ideal) and, where it is not, the info arrays ``command``, ``saturated`` and
    ``rate_limited``."""
    if actuator.ideal:
        return command, {}
    applied = command.copy()
    saturated = np.zeros(command.shape, dtype=np.bool_)
    limited = np.zeros(command.shape, dtype=np.bool_)
    if stepped.any():
        applied[stepped], saturated[stepped], limited[stepped] = actuator.push(command[stepped], stepped)
    return applied, {"command": command, "saturated": saturated, "rate_limited": limited}


def _add(infos: Dict[str, Any], key: str, values: np.ndarray, mask: np.ndarray) -> None:
    """``infos[key]`` and its mask ``infos["_key"]``, as Gymnasium's vector environments set
    them: a key that no sub-environment set is left out."""
    if mask.any():
        infos[key], infos["_" + key] = values, mask


class _Batched(VectorEnv):
    """What the two vector environments share: the sub-environments' generators and seeds,
    the autoreset bookkeeping and the check of a batch of actions."""

    metadata: Dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def _setup(self, single: gymnasium.Env, num_envs: Any, copy: bool) -> None:
        self.num_envs = _env.integer("num_envs", num_envs, 1)
        if not isinstance(copy, (bool, np.bool_)):
            raise TypeError(f"copy must be True or False, got {copy!r}")
        self.copy = bool(copy)
        self.single = single
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(single.observation_space, self.num_envs)
        self.action_space = batch_space(single.action_space, self.num_envs)
        self.render_mode = None
        self._rngs: List[Optional[np.random.Generator]] = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._started = False

    def _seeds(self, seed: Seeds) -> List[Optional[int]]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            return [int(seed) + i for i in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed must be an int or {self.num_envs} seeds (one per sub-environment), got {len(seeds)}")
        return seeds

    def _rng(self, i: int, seed: Optional[int]) -> np.random.Generator:
        """Sub-environment i's generator, reseeded as ``gymnasium.Env.reset(seed=seed)`` does."""
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
        return self._rngs[i]

    def _mask(self, options: Dict[str, Any]) -> np.ndarray:
        mask = options.pop("reset_mask", None)
        if mask is None:
            return np.ones(self.num_envs, dtype=np.bool_)
        if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (self.num_envs,)):
            raise ValueError(f"options['reset_mask'] must be a boolean array of shape ({self.num_envs},)")
        if not mask.any():
            raise ValueError("options['reset_mask'] must reset at least one sub-environment")
        return mask

    def _actions(self, actions: Any, what: str) -> np.ndarray:
        """The K actions' values, refused unless of shape (K, 1) and finite."""
        must = f"the actions must be an array of shape {self.action_space.shape} ({what})"
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{must}, got {actions!r}") from None
        if a.shape != self.action_space.shape:
            raise ValueError(f"{must}, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{must} and finite, got {a[~np.isfinite(a)][0]}")
        return a[:, 0]

    def _out(self, obs: np.ndarray) -> np.ndarray:
        return obs.copy() if self.copy else obs


class OutletVectorEnv(_Batched):
    """K plants of a nonlinear environment (:class:`backstep.traffic.TrafficARZEnv`,
    :class:`backstep.channel.ChannelSaintVenantEnv`) with the same arguments (see the
    module); ``copy=False`` returns the batch's own observation array, overwritten by the
    next step. The baselines are :meth:`open_loop_action`, :meth:`backstepping_action` and
    :meth:`output_feedback_action`, (K, 1) arrays."""

    #: The single environment.
    SINGLE: Any = None

    def __init__(self, num_envs: int = 1, copy: bool = True, **kwargs: Any) -> None:
        self._kwargs = dict(num_envs=num_envs, copy=copy, **kwargs)
        single = self.SINGLE(**kwargs)
        if single.render_mode is not None:
            raise ValueError("the vector environment does not render: use render_mode=None")
        self._setup(single, num_envs, copy)
        self.T, self.dt = single.T, single.dt
        self.low, self.high = float(single.action_space.low[0]), float(single.action_space.high[0])
        self.batch = EpisodeBatch(single._config, self.num_envs, sensor_noise=single.sensor_noise)
        self.actuator = single.actuator.batch(self.num_envs)
        self._obs = np.zeros((self.num_envs, 2 * single.nodes), dtype=np.float64)
        # What rebuilds each sub-environment's episode (pickling): its reset and its actions.
        self._history: List[Optional[Tuple[Tuple[float, int], List[float]]]] = [None] * self.num_envs

    def _draw(self, i: int, seed: Optional[int], options: Dict[str, Any]) -> Tuple[float, int]:
        """Sub-environment i's amplitude and noise seed, drawn as the single env's reset draws them."""
        rng = self._rng(i, seed)
        s = self.single
        if "amplitude" in options:
            a = options["amplitude"]
        elif s.random_amplitude is not None:
            a = float(rng.uniform(*s.random_amplitude))
        else:
            a = s.amplitude
        return a, int(rng.integers(0, 2**63))

    def _reset_rows(self, rows: np.ndarray, seeds: Sequence[Optional[int]], options: Dict[str, Any]) -> Tuple[np.ndarray, np.ndarray]:
        drawn = [self._draw(int(i), seeds[i], options) for i in rows]
        amplitudes = [a for a, _ in drawn]
        deviation = self.batch.reset([int(i) for i in rows], amplitudes, [s for _, s in drawn], self._obs)
        for i, d in zip(rows, drawn):
            self._history[i] = (d, [])
        self.actuator.reset(rows)
        return np.array(amplitudes, dtype=np.float64), deviation

    def reset(self, *, seed: Seeds = None, options: Optional[Dict[str, Any]] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Start the sub-environments' episodes (those of ``options["reset_mask"]``, else all),
        with the options of the single environment's reset."""
        options = dict(options or {})
        mask = self._mask(options)
        unknown = set(options) - {"amplitude"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}: use amplitude")
        if "amplitude" in options:
            options["amplitude"] = self.single._amplitude("reset option amplitude", options["amplitude"])
        seeds = self._seeds(seed)
        rows = np.flatnonzero(mask)
        amplitude, deviation = self._reset_rows(rows, seeds, options)
        self._autoreset[rows] = False
        self._started = True
        infos: Dict[str, Any] = {}
        full = np.zeros(self.num_envs, dtype=np.float64)
        for key, v in (("amplitude", amplitude), ("deviation", deviation)):
            values = full.copy()
            values[rows] = v
            _add(infos, key, values, mask.copy())
        return self._out(self._obs), infos

    def step(self, actions: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Dict[str, Any]]:
        """Hold each outlet value (clipped to the box) over one step dt; autoreset the
        sub-environments that ended at the previous step."""
        _env.require_reset(self._started)
        wanted = self._actions(actions, f"{self.single.ACTION}, one per sub-environment")
        command = np.clip(wanted, self.low, self.high)
        stepped = ~self._autoreset
        q, actuated = _actuate(self.actuator, command, stepped)
        (deviation, time), reasons = self.batch.step(q, stepped.tolist(), self._obs)
        failed = np.array([r is not None for r in reasons], dtype=np.bool_)
        for i in np.flatnonzero(stepped & ~failed):
            self._history[i][1].append(float(q[i]))  # type: ignore[index]
        rewards = -deviation
        terminated = failed.copy()
        truncated = stepped & ~failed & (time >= self.T - 1e-9 * self.T)
        for i in np.flatnonzero(failed):
            # The plant left its physical domain: charged its deviation until T (as the single env).
            left = max(1, int(round((self.T - time[i]) / self.dt)))
            rewards[i] = -deviation[i] * left
        infos: Dict[str, Any] = {}
        reset = np.flatnonzero(self._autoreset)
        amplitude = np.zeros(self.num_envs, dtype=np.float64)
        if reset.size:
            amplitude[reset], deviation[reset] = self._reset_rows(reset, [None] * self.num_envs, {})
            rewards[reset] = 0.0
        _add(infos, "deviation", deviation, np.ones(self.num_envs, dtype=np.bool_))
        _add(infos, self.single.VALUE, np.where(stepped, q, 0.0), stepped.copy())
        _add(infos, "clipped", stepped & (command != wanted), stepped.copy())
        for key, v in actuated.items():
            _add(infos, key, np.where(stepped, v, np.zeros_like(v)), stepped.copy())
        _add(infos, "time", np.where(stepped, time, 0.0), stepped.copy())
        if reset.size:
            _add(infos, "amplitude", amplitude, self._autoreset.copy())
        if failed.any():
            why = np.full(self.num_envs, None, dtype=object)
            why[failed] = [reasons[i] for i in np.flatnonzero(failed)]
            _add(infos, "reason", why, failed)
        self._autoreset = terminated | truncated
        return self._out(self._obs), rewards, terminated, truncated, infos

    def _clipped(self, q: np.ndarray) -> np.ndarray:
        return np.clip(q, self.low, self.high).reshape(self.num_envs, 1)

    def open_loop_action(self) -> np.ndarray:
        """Each sub-environment's equilibrium outflow, (K, 1)."""
        return self._clipped(self.batch.open_loop_values())

    def backstepping_action(self) -> np.ndarray:
        """Each sub-environment's backstepping with the state, clipped to the box, (K, 1)."""
        return self._clipped(self.batch.backstepping_values())

    def output_feedback_action(self) -> np.ndarray:
        """Each sub-environment's backstepping on its observer's estimate, (K, 1)."""
        return self._clipped(self.batch.output_feedback_values())

    def __getstate__(self) -> Dict[str, Any]:
        # The Rust batch does not pickle: the constructor's arguments, each sub-environment's
        # reset and actions (replayed on unpickling: the same bits) and the bookkeeping.
        return {
            "kwargs": self._kwargs, "history": self._history, "rngs": self._rngs,
            "autoreset": self._autoreset, "started": self._started, "obs": self._obs,
            "actuator": self.actuator,
        }

    def __setstate__(self, state: Dict[str, Any]) -> None:
        self.__init__(**state["kwargs"])  # type: ignore[misc]
        history = state["history"]
        rows = [i for i, h in enumerate(history) if h is not None]
        if rows:
            self.batch.reset(rows, [history[i][0][0] for i in rows], [history[i][0][1] for i in rows], self._obs)
            actions = [h[1] if h is not None else [] for h in history]
            for j in range(max(len(a) for a in actions)):
                active = [len(a) > j for a in actions]
                self.batch.step([a[j] if len(a) > j else 0.0 for a in actions], active, self._obs)
        self._history = [None if h is None else (h[0], list(h[1])) for h in history]
        self._rngs, self._started = state["rngs"], state["started"]
        self._autoreset = state["autoreset"].copy()
        # A row whose last step left the physical domain holds the state before it, as here.
        self._obs[...] = state["obs"]
        self.actuator = copy.deepcopy(state["actuator"])


class TrafficARZVectorEnv(OutletVectorEnv):
    """K roads of :class:`backstep.traffic.TrafficARZEnv` (see :class:`OutletVectorEnv`)."""

    SINGLE = TrafficARZEnv


class ChannelSaintVenantVectorEnv(OutletVectorEnv):
    """K reaches of :class:`backstep.channel.ChannelSaintVenantEnv` (see :class:`OutletVectorEnv`)."""

    SINGLE = ChannelSaintVenantEnv


class HyperbolicVectorEnv(_Batched):
    """K plants of :class:`backstep.gym.HyperbolicEnv` with the same arguments (see the
    module); ``copy=False`` returns the batch's own observation array (for the full
    observation), overwritten by the next step. The baselines are :meth:`backstepping_action`
    (the true couplings' gains on each true state, as :class:`backstep.gym.BacksteppingPolicy`)
    and :meth:`open_loop_action` (U = 0), (K, 1) arrays."""

    def __init__(self, num_envs: int = 1, copy: bool = True, **kwargs: Any) -> None:
        self._kwargs = dict(num_envs=num_envs, copy=copy, **kwargs)
        single = HyperbolicEnv(**kwargs)
        if single.render_mode is not None:
            raise ValueError("the vector environment does not render: use render_mode=None")
        self._setup(single, num_envs, copy)
        p = single.params
        self.batch = PlantBatch(
            self.num_envs, p["lam"], p["mu"], p["q"], None if p["m"] is None else list(p["m"]),
            p["n"], p["dt"], p["scheme"], config=p["config"],
        )
        self.n, self.dt = single.n, single.dt
        self.actuator = single.actuator.batch(self.num_envs)
        self.msv, self.mcv = single.max_state_value, single.max_control_value
        self._state = np.zeros((self.num_envs, 2, self.n + 1), dtype=np.float64)
        self._k = np.zeros(self.num_envs, dtype=np.int64)
        self._gains: Optional[Tuple[np.ndarray, np.ndarray]] = None
        self._last = np.zeros(self.observation_space.shape, dtype=np.float64)

    def _observe(self, rows: np.ndarray) -> np.ndarray:
        """The observations of ``rows`` (the noise drawn from each row's generator in turn)."""
        s = self.single
        state = self._state[rows]
        if s.observation == "full":
            obs = state
        elif s.observation == "anti-collocated":
            obs = state[:, 1, :1].copy()
        else:
            obs = state[:, 0, -1:].copy()
        if s.sensor_noise > 0:
            for j, i in enumerate(rows):
                obs[j] = obs[j] + s.sensor_noise * self._rngs[i].standard_normal(obs[j].shape)
        return obs

    def _reset_rows(self, rows: np.ndarray, seeds: Sequence[Optional[int]], options: Dict[str, Any]) -> None:
        s = self.single
        for i in rows:
            rng = self._rng(int(i), seeds[i])
            psi0, phi0 = s.init(rng, s.x)
            given = {"psi0": psi0, "phi0": phi0, **options}
            psi = np.ascontiguousarray(given["psi0"], dtype=np.float64)
            phi = np.ascontiguousarray(given["phi0"], dtype=np.float64)
            self.batch.reset(int(i), psi, phi)
            self._state[i, 0], self._state[i, 1] = psi, phi
        self._k[rows] = 0
        self.actuator.reset(rows)

    def reset(self, *, seed: Seeds = None, options: Optional[Dict[str, Any]] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Start the sub-environments' episodes (those of ``options["reset_mask"]``, else all),
        with the options of :meth:`HyperbolicEnv.reset`."""
        options = dict(options or {})
        mask = self._mask(options)
        unknown = set(options) - {"psi0", "phi0"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}: use psi0 and phi0")
        x = self.single.x
        for key in ("psi0", "phi0"):
            if key in options:
                v = np.asarray(options[key], dtype=np.float64)
                if v.ndim == 0:
                    v = np.full_like(x, float(v))
                if v.shape != x.shape:
                    raise ValueError(f"reset option {key} must be a number or {self.n + 1} grid values, got shape {v.shape}")
                options[key] = v
        rows = np.flatnonzero(mask)
        self._reset_rows(rows, self._seeds(seed), options)
        self._autoreset[rows] = False
        self._started = True
        obs = self._last.copy()
        obs[rows] = self._observe(rows)
        self._last = obs
        infos: Dict[str, Any] = {}
        _add(infos, "t", np.zeros(self.num_envs), mask.copy())
        return self._out(obs), infos

    def step(self, actions: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Dict[str, Any]]:
        """Hold each U over [t, t + dt]; reward -(||psi||^2 + ||phi||^2) dt after it; autoreset
        the sub-environments that ended at the previous step."""
        _env.require_reset(self._started)
        a = self._actions(actions, "the boundary values U")
        if self.single.normalize:
            a = a * self.mcv
        command = np.clip(a, -self.mcv, self.mcv)
        stepped = ~self._autoreset
        u, actuated = _actuate(self.actuator, command, stepped)
        psi_norm, phi_norm = self.batch.step(u, stepped.tolist(), self._state)
        self._k[stepped] += 1
        # Python floats, as the single environment squares them.
        energy = np.array([p**2 + f**2 for p, f in zip(psi_norm.tolist(), phi_norm.tolist())])
        state = self._state
        blown = stepped & (~np.isfinite(state).all(axis=(1, 2)) | (np.abs(state).max(axis=(1, 2)) > self.msv))
        reset = np.flatnonzero(self._autoreset)
        if reset.size:
            self._reset_rows(reset, [None] * self.num_envs, {})
        obs = self._observe(np.arange(self.num_envs))
        for i in np.flatnonzero(blown):
            obs[i] = np.clip(np.nan_to_num(obs[i], nan=0.0), -self.msv, self.msv)
            if not np.isfinite(energy[i]):
                energy[i] = self.msv**2
        rewards = np.where(stepped, -energy * self.dt, 0.0)
        truncated = stepped & (self._k >= self.single.steps) & ~blown
        infos: Dict[str, Any] = {}
        every = np.ones(self.num_envs, dtype=np.bool_)
        _add(infos, "t", self._k * self.dt, every)
        _add(infos, "u", np.where(stepped, u, 0.0), stepped.copy())
        _add(infos, "clipped", stepped & (command != a), stepped.copy())
        for key, v in actuated.items():
            _add(infos, key, np.where(stepped, v, np.zeros_like(v)), stepped.copy())
        _add(infos, "norm", np.where(stepped, psi_norm + phi_norm, 0.0), stepped.copy())
        self._autoreset = blown | truncated
        self._last = obs
        return self._out(obs), rewards, blown.copy(), truncated, infos

    def backstepping_action(self) -> np.ndarray:
        """U = int alpha(1, xi) psi + int beta(1, xi) phi for each sub-environment's state,
        clipped to the action box, (K, 1)."""
        if self._gains is None:
            full = HyperbolicEnv(**{**self.single._args, "observation": "full", "sensor_noise": 0.0})
            policy = BacksteppingPolicy(full)
            self._gains = (policy.alpha, policy.beta)
        alpha, beta = self._gains
        u = np.array([backstepping_u(alpha, beta, s[0], s[1]) for s in self._state])
        if self.single.normalize:
            u /= self.mcv
        bound = self.single_action_space.high[0]
        return np.clip(u, -bound, bound).reshape(self.num_envs, 1)

    def open_loop_action(self) -> np.ndarray:
        """U = 0 for every sub-environment, (K, 1)."""
        return np.zeros((self.num_envs, 1), dtype=np.float64)

    def __getstate__(self) -> Dict[str, Any]:
        # The Rust batch does not pickle: the constructor's arguments, the states (put back
        # into the rebuilt batch) and the bookkeeping.
        return {
            "kwargs": self._kwargs, "state": self._state, "k": self._k, "last": self._last,
            "rngs": self._rngs, "autoreset": self._autoreset, "started": self._started,
            "actuator": self.actuator,
        }

    def __setstate__(self, state: Dict[str, Any]) -> None:
        self.__init__(**state["kwargs"])  # type: ignore[misc]
        self._state[...] = state["state"]
        for i, s in enumerate(self._state):
            # A state that blew up is reset at the next step before it is used.
            if np.isfinite(s).all():
                self.batch.reset(i, np.ascontiguousarray(s[0]), np.ascontiguousarray(s[1]))
        self._k, self._last = state["k"].copy(), state["last"].copy()
        self._rngs, self._started = state["rngs"], state["started"]
        self._autoreset = state["autoreset"].copy()
        self.actuator = copy.deepcopy(state["actuator"])


VECTOR_ENVS = {
    "backstep/TrafficARZ-v0": TrafficARZVectorEnv,
    "backstep/ChannelSaintVenant-v0": ChannelSaintVenantVectorEnv,
    "backstep/Hyperbolic2x2-v0": HyperbolicVectorEnv,
}


def make_vec(id: str, num_envs: int = 1, **kwargs: Any) -> VectorEnv:
    """The native vector environment of ``id`` (``"backstep/TrafficARZ-v0"``,
    ``"backstep/ChannelSaintVenant-v0"`` or ``"backstep/Hyperbolic2x2-v0"``) with ``num_envs`` sub-environments, each the single
    environment of ``gymnasium.make(id, **kwargs)``; ``copy=False`` returns the batch's own
    observation array."""
    if id not in VECTOR_ENVS:
        raise ValueError(f"unknown environment {id!r}: use one of {', '.join(map(repr, VECTOR_ENVS))}")
    return VECTOR_ENVS[id](num_envs=num_envs, **kwargs)
