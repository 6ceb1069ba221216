"""The plant as a Gymnasium environment (needs ``pip install gymnasium``).

    psi_t + lam psi_x = m1 psi + m2 phi,   psi(0, t) = q phi(0, t)
    phi_t - mu  phi_x = m3 psi + m4 phi,   phi(1, t) = U(t)

One :meth:`HyperbolicEnv.step` holds the action U over one control step dt. The observation
is the state on the grid, ``obs[0] = psi(x_j)``, ``obs[1] = phi(x_j)``, j = 0..N, or with
``observation="anti-collocated"`` / ``"collocated"`` the one boundary measurement
y0 = phi(0) / y1 = psi(1) (shape (1,)), plus seeded Gaussian noise of ``sensor_noise``; the reward
is ``-(||psi||^2 + ||phi||^2) dt`` (L2 norms by the trapezoidal rule) after the step. The action
must have shape (1,) and be finite; beyond ``max_control_value`` it is clipped
(``info["clipped"]``). As in
PDEControlGym's hyperbolic environments, an episode is truncated at ``T`` and terminated
early when the state leaves ``[-max_state_value, max_state_value]``; ``normalize=True``
scales the action from [-1, 1] to ``[-max_control_value, max_control_value]``;
``reset_init_condition_func(rng, x)`` returns the initial ``(psi, phi)``. ``delay``, ``hold``,
``saturation`` and ``rate_limit`` put the closed loop's actuator (``[actuator]``,
docs/actuation.md) between the action and the plant: the U of step k acts ``delay`` later, is
updated only at the multiples of ``hold`` (a whole number of steps dt) and held between,
changes by at most ``rate_limit * dt`` a step and stays within ``[-saturation, saturation]``;
``info["u"]`` is then what reached the plant, ``info["command"]`` the action's U and
``info["saturated"]``, ``info["rate_limited"]`` whether those bounds cut it. ``render_mode`` is
``"rgb_array"`` (:meth:`HyperbolicEnv.render` returns a frame of psi, phi and U) or
``"human"`` (the same frame in a matplotlib window). Environments pickle (for subprocess
vector environments) with their state.

:class:`BacksteppingPolicy` is the baseline: backstepping with the true couplings.

Registered as ``backstep/Hyperbolic2x2-v0``::

    import gymnasium as gym
    import backstep.gym
    env = gym.make("backstep/Hyperbolic2x2-v0")
"""

import copy
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as e:  # pragma: no cover - exercised only without gymnasium
    raise ImportError(
        "backstep.gym needs gymnasium: pip install gymnasium (the rest of backstep works without it)"
    ) from e
import numpy as np

from backstep import _env
from backstep._backstep import Plant, backstepping_u, kernels

PAPER_M = (0.4, 0.6, 1.0, 0.8)


def paper_init(rng: np.random.Generator, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """The paper's initial state, psi = 1 and phi = 2 sin(10 x) + 3 (``rng`` unused)."""
    return np.ones_like(x), 2.0 * np.sin(10.0 * x) + 3.0


def random_init(rng: np.random.Generator, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """The paper's initial state with seeded random levels: psi = a, phi = b sin(10 x) + c with
    a ~ U(0.5, 1.5), b ~ U(1, 3), c ~ U(2, 4)."""
    a, b, c = rng.uniform([0.5, 1.0, 2.0], [1.5, 3.0, 4.0])
    return np.full_like(x, a), b * np.sin(10.0 * x) + c


def l2_norm(f: np.ndarray, dx: float) -> float:
    """The L2 norm on the grid by the trapezoidal rule."""
    sq = f * f
    return float(np.sqrt(dx * (sq.sum() - 0.5 * (sq[0] + sq[-1]))))


class HyperbolicEnv(_env.Rebuilt, gymnasium.Env):
    """The 2x2 hyperbolic plant with boundary control U = phi(1, t).

    Args:
        lam, mu, q, m: the plant (default: the paper's, lam = mu = q = 1,
            m = (0.4, 0.6, 1, 0.8)).
        n: intervals of the grid (dx = 1/n).
        dt: control step.
        T: episode length (truncation), in time units.
        scheme: ``"characteristic"`` or ``"upwind"``.
        max_state_value: the episode terminates once |psi| or |phi| exceeds it.
        max_control_value: bound of the action U.
        normalize: actions in [-1, 1], scaled to the bound.
        reset_init_condition_func: ``(rng, x) -> (psi, phi)``; default :func:`random_init`.
        config: an experiment TOML path or mapping (or a mapping of its plant table) whose
            ``[sim.plant]`` is the plant, coefficients that vary in x included; ``lam``,
            ``mu``, ``q``, ``m`` override it when given.
        observation: ``"full"`` (the state), ``"anti-collocated"`` (y0 = phi(0)) or
            ``"collocated"`` (y1 = psi(1)).
        sensor_noise: standard deviation of Gaussian noise on the observation (seeded by
            :meth:`reset`'s seed).
        render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
        delay: input delay (time units, >= 0): the U of an action acts that much later (U = 0
            before), linear between steps when not a whole number of dt.
        hold: zero-order hold period (a whole number of steps dt; 0: none): U is updated at
            its multiples only.
        saturation: bound on |U| at the plant (beside ``max_control_value``, the action's).
        rate_limit: bound on |dU/dt| at the plant.
    """

    metadata: Dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": 30}
    OBSERVATIONS = ("full", "anti-collocated", "collocated")

    def __init__(
        self,
        lam: Optional[float] = None,
        mu: Optional[float] = None,
        q: Optional[float] = None,
        m: Optional[Sequence[float]] = None,
        n: int = 50,
        dt: float = 0.005,
        T: float = 10.0,
        scheme: str = "characteristic",
        max_state_value: float = 1e8,
        max_control_value: float = 1e4,
        normalize: bool = False,
        reset_init_condition_func: Optional[
            Callable[[np.random.Generator, np.ndarray], Tuple[np.ndarray, np.ndarray]]
        ] = None,
        config: Any = None,
        observation: str = "full",
        sensor_noise: float = 0.0,
        render_mode: Optional[str] = None,
        delay: float = 0.0,
        hold: float = 0.0,
        saturation: Optional[float] = None,
        rate_limit: Optional[float] = None,
    ) -> None:
        super().__init__()
        self._args = dict(
            lam=lam, mu=mu, q=q, m=m, n=n, dt=dt, T=T, scheme=scheme,
            max_state_value=max_state_value, max_control_value=max_control_value,
            normalize=normalize, reset_init_condition_func=reset_init_condition_func,
            config=config, observation=observation, sensor_noise=sensor_noise,
            render_mode=render_mode, delay=delay, hold=hold, saturation=saturation,
            rate_limit=rate_limit,
        )
        dt = _env.number("dt", dt, positive=True)
        T = _env.number("T", T)
        if T < dt:
            raise ValueError(f"T must be at least one time step dt = {dt}, got {T}")
        n = _env.integer("n", n, 2)
        if observation not in self.OBSERVATIONS:
            raise ValueError(f"unknown observation {observation!r}: use one of {', '.join(self.OBSERVATIONS)}")
        sensor_noise = _env.number("sensor_noise", sensor_noise, non_negative=True)
        max_state_value = _env.number("max_state_value", max_state_value, positive=True)
        max_control_value = _env.number("max_control_value", max_control_value, positive=True)
        if not isinstance(normalize, (bool, np.bool_)):
            raise TypeError(f"normalize must be True or False, got {normalize!r}")
        self.actuator = _env.Actuator(dt, delay=delay, hold=hold, saturation=saturation, rate_limit=rate_limit)
        self.observation, self.sensor_noise = observation, sensor_noise
        self.render_mode = _env.render_mode(render_mode, self.metadata)
        self.plant = Plant(lam, mu, q, None if m is None else list(m), n, dt, scheme, config=config)
        self.params = dict(
            lam=lam, mu=mu, q=q, m=None if m is None else tuple(m), n=n, dt=dt, scheme=scheme, config=config
        )
        self.n, self.dt, self.T = n, dt, T
        self.steps = int(round(T / dt))
        self.x = self.plant.x
        self.max_state_value = float(max_state_value)
        self.max_control_value = float(max_control_value)
        self.normalize = normalize
        self.init = reset_init_condition_func or random_init
        bound = 1.0 if normalize else self.max_control_value
        self.action_space = spaces.Box(-bound, bound, shape=(1,), dtype=np.float64)
        shape = (2, n + 1) if observation == "full" else (1,)
        self.observation_space = spaces.Box(
            -self.max_state_value, self.max_state_value, shape=shape, dtype=np.float64
        )
        self.k = 0
        self.u = 0.0
        self._started = False
        self._window = None

    def _state(self) -> np.ndarray:
        return np.stack([self.plant.psi, self.plant.phi])

    def _obs(self) -> np.ndarray:
        state = self._state()
        if self.observation == "full":
            obs = state
        elif self.observation == "anti-collocated":
            obs = state[1, :1].copy()
        else:
            obs = state[0, -1:].copy()
        if self.sensor_noise > 0:
            obs = obs + self.sensor_noise * self.np_random.standard_normal(obs.shape)
        return obs

    def control(self, action: np.ndarray) -> float:
        """U from an action of shape (1,) (scaled when ``normalize``, clipped to the bound)."""
        return self._control(action)[0]

    def _control(self, action: np.ndarray) -> Tuple[float, bool]:
        """U and whether the bound clipped it."""
        a = _env.action_value(action, self.action_space, "the boundary value U")
        if self.normalize:
            a *= self.max_control_value
        u = float(np.clip(a, -self.max_control_value, self.max_control_value))
        return u, u != a

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Start an episode from ``reset_init_condition_func(self.np_random, x)``, or from
        ``options["psi0"]``, ``options["phi0"]`` (arrays on the grid) when given."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"psi0", "phi0"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}: use psi0 and phi0")
        psi0, phi0 = self.init(self.np_random, self.x)
        given = {"psi0": psi0, "phi0": phi0}
        for key in ("psi0", "phi0"):
            if key in options:
                v = np.asarray(options[key], dtype=np.float64)
                if v.ndim == 0:
                    v = np.full_like(self.x, float(v))
                if v.shape != self.x.shape:
                    raise ValueError(f"reset option {key} must be a number or {self.n + 1} grid values, got shape {v.shape}")
                given[key] = v
        self.plant.reset(
            np.ascontiguousarray(given["psi0"], dtype=np.float64),
            np.ascontiguousarray(given["phi0"], dtype=np.float64),
        )
        self.k, self.u, self._started = 0, 0.0, True
        self.actuator.reset()
        if self.render_mode == "human":
            self.render()
        return self._obs(), {"t": 0.0}

    def step(
        self, action: np.ndarray
    ) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """Hold U = action (through the actuator) over [t, t + dt]; reward
        -(||psi||^2 + ||phi||^2) dt after it."""
        _env.require_reset(self._started)
        command, clipped = self._control(action)
        u, actuated = command, {}
        if not self.actuator.ideal:
            applied, saturated, limited = self.actuator.push(np.array([command]))
            u = float(applied[0])
            actuated = {"command": command, "saturated": bool(saturated[0]), "rate_limited": bool(limited[0])}
        self.plant.step(u)
        self.k += 1
        self.u = u
        state = self._state()
        energy = self.plant.psi_norm**2 + self.plant.phi_norm**2
        blown = not np.all(np.isfinite(state)) or np.max(np.abs(state)) > self.max_state_value
        obs = self._obs()
        if blown:
            obs = np.clip(np.nan_to_num(obs, nan=0.0), -self.max_state_value, self.max_state_value)
            energy = self.max_state_value**2 if not np.isfinite(energy) else energy
        reward = -energy * self.dt
        truncated = self.k >= self.steps and not blown
        info = {"t": self.k * self.dt, "u": u, "clipped": clipped, "norm": self.plant.psi_norm + self.plant.phi_norm, **actuated}
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(blown), bool(truncated), info

    def render(self) -> Optional[np.ndarray]:
        """A frame (H, W, 3, uint8) of psi (blue), phi (red) over x and the control U (the
        bar at the right); ``"human"`` shows it with matplotlib."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode: pass render_mode='rgb_array' to the constructor")
            return None
        frame = _env.frame(self.plant.psi, self.plant.phi, self.u, self.max_control_value)
        if self.render_mode == "rgb_array":
            return frame
        import matplotlib.pyplot as plt  # needs a display; only for "human"

        if self._window is None:
            plt.ion()
            fig, ax = plt.subplots()
            self._window = (fig, ax.imshow(frame))
        fig, image = self._window
        image.set_data(frame)
        fig.canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None

    def _snapshot(self) -> Any:
        # The Rust plant does not pickle: its state, to put back into the rebuilt one.
        return {
            "psi": self.plant.psi, "phi": self.plant.phi, "k": self.k, "u": self.u, "started": self._started,
            "actuator": self.actuator,
        }

    def _restore(self, snapshot: Any) -> None:
        self.plant.reset(snapshot["psi"], snapshot["phi"])
        self.k, self.u, self._started = snapshot["k"], snapshot["u"], snapshot["started"]
        self.actuator = copy.deepcopy(snapshot["actuator"])


class BacksteppingPolicy:
    """The baseline: U = int alpha(1, xi) psi + int beta(1, xi) phi with the gains for the
    true plant of ``env`` (or for couplings ``m``), from the numerical kernel solver (the
    varying march for a plant whose coefficients vary in x)."""

    def __init__(self, env: HyperbolicEnv, m: Optional[Sequence[float]] = None) -> None:
        p = env.unwrapped.params if hasattr(env, "unwrapped") else env.params
        self.env = env.unwrapped if hasattr(env, "unwrapped") else env
        if self.env.observation != "full":
            raise ValueError("the backstepping policy reads the whole state: use observation='full'")
        m = m if m is not None else p["m"]
        g = kernels(
            p["lam"], p["mu"], p["q"], None if m is None else list(m), p["n"], config=p["config"]
        )
        self.alpha, self.beta = g["alpha_row"], g["beta_row"]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The action for an observation (scaled to [-1, 1] when the env normalizes)."""
        obs = np.asarray(obs, dtype=np.float64)
        u = backstepping_u(self.alpha, self.beta, np.ascontiguousarray(obs[0]), np.ascontiguousarray(obs[1]))
        if self.env.normalize:
            u /= self.env.max_control_value
        bound = self.env.action_space.high[0]
        return np.array([np.clip(u, -bound, bound)], dtype=np.float64)


ENV_ID = "backstep/Hyperbolic2x2-v0"
if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID, entry_point="backstep.gym:HyperbolicEnv", vector_entry_point="backstep.vector:HyperbolicVectorEnv"
    )

# The nonlinear environments register themselves: backstep/TrafficARZ-v0 and
# backstep/ChannelSaintVenant-v0.
import backstep.channel  # noqa: E402,F401
import backstep.traffic  # noqa: E402,F401


def make_vec(id: str, num_envs: int = 1, **kwargs: Any) -> "gymnasium.vector.VectorEnv":
    """The native vector environment of ``id`` with ``num_envs`` sub-environments, each
    ``gymnasium.make(id, **kwargs)``, stepped together in one Rust call (see
    :mod:`backstep.vector`)."""
    from backstep import vector

    return vector.make_vec(id, num_envs=num_envs, **kwargs)
