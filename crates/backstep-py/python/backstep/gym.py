"""The plant as a Gymnasium environment (needs ``pip install gymnasium``).

    psi_t + lam psi_x = m1 psi + m2 phi,   psi(0, t) = q phi(0, t)
    phi_t - mu  phi_x = m3 psi + m4 phi,   phi(1, t) = U(t)

One :meth:`HyperbolicEnv.step` holds the action U over one control step dt. The observation
is the state on the grid, ``obs[0] = psi(x_j)``, ``obs[1] = phi(x_j)``, j = 0..N; the reward
is ``-(||psi||^2 + ||phi||^2) dt`` (L2 norms by the trapezoidal rule) after the step. As in
PDEControlGym's hyperbolic environments, an episode is truncated at ``T`` and terminated
early when the state leaves ``[-max_state_value, max_state_value]``; ``normalize=True``
scales the action from [-1, 1] to ``[-max_control_value, max_control_value]``;
``reset_init_condition_func(rng, x)`` returns the initial ``(psi, phi)``.

:class:`BacksteppingPolicy` is the baseline: backstepping with the true couplings.

Registered as ``backstep/Hyperbolic2x2-v0``::

    import gymnasium as gym
    import backstep.gym
    env = gym.make("backstep/Hyperbolic2x2-v0")
"""

from typing import Any, Callable, Dict, Optional, Sequence, Tuple

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as e:  # pragma: no cover - exercised only without gymnasium
    raise ImportError(
        "backstep.gym needs gymnasium: pip install gymnasium (the rest of backstep works without it)"
    ) from e
import numpy as np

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


class HyperbolicEnv(gymnasium.Env):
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
    """

    metadata: Dict[str, Any] = {"render_modes": []}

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
    ) -> None:
        super().__init__()
        if not (T >= dt > 0):
            raise ValueError(f"invalid parameter T = {T}: must be at least one time step dt = {dt}")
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
        self.observation_space = spaces.Box(
            -self.max_state_value, self.max_state_value, shape=(2, n + 1), dtype=np.float64
        )
        self.k = 0

    def _obs(self) -> np.ndarray:
        return np.stack([self.plant.psi, self.plant.phi])

    def control(self, action: np.ndarray) -> float:
        """U from an action (scaled when ``normalize``, clipped to the bound)."""
        a = float(np.asarray(action, dtype=np.float64).reshape(-1)[0])
        if self.normalize:
            a *= self.max_control_value
        return float(np.clip(a, -self.max_control_value, self.max_control_value))

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Start an episode from ``reset_init_condition_func(self.np_random, x)``, or from
        ``options["psi0"]``, ``options["phi0"]`` (arrays on the grid) when given."""
        super().reset(seed=seed)
        options = options or {}
        if "psi0" in options or "phi0" in options:
            psi0 = np.asarray(options["psi0"], dtype=np.float64)
            phi0 = np.asarray(options["phi0"], dtype=np.float64)
        else:
            psi0, phi0 = self.init(self.np_random, self.x)
        self.plant.reset(np.ascontiguousarray(psi0, dtype=np.float64), np.ascontiguousarray(phi0, dtype=np.float64))
        self.k = 0
        return self._obs(), {"t": 0.0}

    def step(
        self, action: np.ndarray
    ) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """Hold U = action over [t, t + dt]; reward -(||psi||^2 + ||phi||^2) dt after it."""
        u = self.control(action)
        self.plant.step(u)
        self.k += 1
        obs = self._obs()
        energy = self.plant.psi_norm**2 + self.plant.phi_norm**2
        blown = not np.all(np.isfinite(obs)) or np.max(np.abs(obs)) > self.max_state_value
        if blown:
            obs = np.clip(np.nan_to_num(obs, nan=0.0), -self.max_state_value, self.max_state_value)
            energy = self.max_state_value**2 if not np.isfinite(energy) else energy
        reward = -energy * self.dt
        truncated = self.k >= self.steps and not blown
        info = {"t": self.k * self.dt, "u": u, "norm": self.plant.psi_norm + self.plant.phi_norm}
        return obs, float(reward), bool(blown), bool(truncated), info


class BacksteppingPolicy:
    """The baseline: U = int alpha(1, xi) psi + int beta(1, xi) phi with the gains for the
    true plant of ``env`` (or for couplings ``m``), from the numerical kernel solver (the
    varying march for a plant whose coefficients vary in x)."""

    def __init__(self, env: HyperbolicEnv, m: Optional[Sequence[float]] = None) -> None:
        p = env.unwrapped.params if hasattr(env, "unwrapped") else env.params
        self.env = env.unwrapped if hasattr(env, "unwrapped") else env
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
    gymnasium.register(id=ENV_ID, entry_point="backstep.gym:HyperbolicEnv")
