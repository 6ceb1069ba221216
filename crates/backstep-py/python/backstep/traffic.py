"""Freeway traffic on the nonlinear Aw-Rascle-Zhang model as a Gymnasium environment (needs
``pip install gymnasium``).

    rho_t + (rho v)_x = 0,   (v + p(rho))_t + v (v + p(rho))_x = (V(rho) - v) / tau

on a 500 m stretch with the parameters of Yu & Krstic (2019) and PDEControlGym's traffic
environment (v_m = 40 m/s, rho_m = 0.16 veh/m, tau = 60 s, congested equilibrium
rho* = 0.12 veh/m, v* = 10 m/s), solved by backstep's finite volumes. The inflow q* = rho* v*
is held at x = 0; the action is the outlet flow q(L) in veh/s, clipped to [0.8, 1.2] q*, held
over one step dt = 0.25 s. The observation is the density (veh/m) and then the speed (m/s) at
``nodes`` points (default 51, dx = 10 m); the reward after each step is
``-(||rho - rho*|| / rho* + ||v - v*|| / v*)``, L2 norms on x/L in [0, 1]. An episode ends
(``truncated``) when the simulated time reaches T = 240 s: 960 steps. An action outside the box
is clipped to it (``info["clipped"]``); one of another shape than (1,), empty, None or NaN is
refused. A step that would leave the road's physical domain (0 < rho <= rho_m, v >= 0: an
outlet held below the inflow fills the road) ends the episode (``terminated``) on the last
physical state, with ``info["reason"]`` naming the quantity and a reward of its deviation
times the steps left to T; no observation is ever outside the domain. ``render_mode="rgb_array"`` draws the relative
deviations of rho (blue) and v (red) and that of the outlet flow (the bar); the environment
pickles with its episode (rebuilt by replaying its actions).

The road is ``cells`` finite volumes (default 200); ``cells=PDECONTROLGYM_CELLS`` (51) is
PDEControlGym's resolution, about three times faster per step (docs/python.md gives its cost
in accuracy). :func:`backstep.gym.make_vec` runs K roads in one Rust call per step.

The initial state is the benchmark's density wave rho*(1 + a sin(3 pi x / L)) at the flow q*,
a = 0.1; with ``random_amplitude=(lo, hi)`` each reset draws a from the seeded generator.
The baselines give the action for the current state:

* :meth:`TrafficARZEnv.open_loop_action` -- the equilibrium outflow q*;
* :meth:`TrafficARZEnv.backstepping_action` -- backstepping with the state (designed on the
  linearisation, docs/nonlinear.md);
* :meth:`TrafficARZEnv.output_feedback_action` -- backstepping on an observer fed by a loop
  detector at the inlet (the speed v(0, t), with seeded noise ``sensor_noise`` in units of v*).

Registered as ``backstep/TrafficARZ-v0``::

    import gymnasium as gym
    import backstep.gym
    env = gym.make("backstep/TrafficARZ-v0")
"""

from typing import Any, Dict, List, Optional, Tuple

import gymnasium
import numpy as np
from gymnasium import spaces

from backstep import _env
from backstep._backstep import DivergedError, NonlinearEpisode, simulate

RHO_STAR = 0.12
V_STAR = 10.0
Q_STAR = RHO_STAR * V_STAR
#: The initial wave's largest relative amplitude: rho*(1 + a) stays below the jam density.
MAX_AMPLITUDE = 1 / 3
#: The most finite volumes.
MAX_CELLS = 100_000
#: PDEControlGym's resolution of the road (its traffic environment's 51 nodes), for ``cells=``.
PDECONTROLGYM_CELLS = 51


class TrafficARZEnv(_env.Rebuilt, gymnasium.Env):
    """The nonlinear ARZ road with the outlet flow as the action (see the module).

    Args:
        T: episode length (s), at least one step dt.
        dt: control step (s), > 0.
        nodes: observation points (an integer >= 5).
        cells: finite volumes (an integer in 4..=100000; cells² T at most about 10^10 cell
            updates in all, as for a run).
        amplitude: relative amplitude a of the initial wave, |a| < 1/3 (from a = 0.31 on the
            wave itself compresses above the jam density within seconds, at the inlet, and the
            episode ends; a = -0.33 settles).
        random_amplitude: a pair (low, high) in (-1/3, 1/3) to draw a from at each reset.
        sensor_noise: the loop detector's noise (units of v*), >= 0.
        tau: relaxation time (s), > 0.
        render_mode: ``None`` or ``"rgb_array"``.
    """

    metadata: Dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        T: float = 240.0,
        dt: float = 0.25,
        nodes: int = 51,
        cells: int = 200,
        amplitude: float = 0.1,
        random_amplitude: Optional[Tuple[float, float]] = None,
        sensor_noise: float = 0.0,
        tau: float = 60.0,
        render_mode: Optional[str] = None,
    ) -> None:
        super().__init__()
        self._args = dict(
            T=T, dt=dt, nodes=nodes, cells=cells, amplitude=amplitude, random_amplitude=random_amplitude,
            sensor_noise=sensor_noise, tau=tau, render_mode=render_mode,
        )
        self.dt = _env.number("dt", dt, positive=True)
        self.T = _env.number("T", T)
        if self.T < self.dt:
            raise ValueError(f"T must be at least one step dt = {self.dt}, got {self.T}")
        self.nodes = _env.integer("nodes", nodes, 5)
        cells = _env.integer("cells", cells, 4)
        if cells > MAX_CELLS:
            raise ValueError(f"cells must be an integer <= {MAX_CELLS}, got {cells}")
        self.amplitude = _amplitude("amplitude", amplitude)
        if random_amplitude is not None:
            lo, hi = _env.pair("random_amplitude", random_amplitude)
            _amplitude("random_amplitude[0]", lo)
            _amplitude("random_amplitude[1]", hi)
            random_amplitude = (lo, hi)
        self.random_amplitude = random_amplitude
        self.sensor_noise = _env.number("sensor_noise", sensor_noise, non_negative=True)
        tau = _env.number("tau", tau, positive=True)
        self.render_mode = _env.render_mode(render_mode, self.metadata)
        self._config: Dict[str, Any] = {
            "sim": {"n": self.nodes - 1, "dt": self.dt, "t_final": self.T},
            "model": {"kind": "arz", "cells": cells, "arz": {"tau": tau}},
        }
        self.action_space = spaces.Box(0.8 * Q_STAR, 1.2 * Q_STAR, shape=(1,), dtype=np.float64)
        self.observation_space = spaces.Box(0.0, np.inf, shape=(2 * self.nodes,), dtype=np.float64)
        # Built here so that a bad setting fails at construction (the work of an episode
        # checked as for a run of the same road); reset() starts the episode.
        simulate("open-loop", config=self._config, plant="nonlinear", snapshots=0, dry_run=True)
        self._episode = self._new_episode(self.amplitude, 0)
        self._reset_args: Tuple[float, int] = (self.amplitude, 0)
        self._actions: List[float] = []
        self._started = False
        self._q = Q_STAR

    def _new_episode(self, amplitude: float, seed: int) -> NonlinearEpisode:
        return NonlinearEpisode(self._config, amplitude=amplitude, sensor_noise=self.sensor_noise, seed=seed)

    def _obs(self) -> np.ndarray:
        rho, v = self._episode.fields()
        return np.concatenate([rho, v]).astype(np.float64)

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Start an episode from the wave of amplitude ``options["amplitude"]``, else one drawn
        from ``random_amplitude``, else ``amplitude``."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"amplitude"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}: use amplitude")
        if "amplitude" in options:
            a = _amplitude("reset option amplitude", options["amplitude"])
        elif self.random_amplitude is not None:
            a = float(self.np_random.uniform(*self.random_amplitude))
        else:
            a = self.amplitude
        noise_seed = int(self.np_random.integers(0, 2**63))
        self._episode = self._new_episode(a, noise_seed)
        self._reset_args, self._actions, self._started, self._q = (a, noise_seed), [], True, Q_STAR
        return self._obs(), {"amplitude": a, "deviation": self._episode.deviation()}

    def step(self, action: np.ndarray) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """Hold the outlet flow ``action`` (veh/s, clipped to the box) over one step dt."""
        _env.require_reset(self._started)
        wanted = _env.action_value(action, self.action_space, "the outlet flow in veh/s")
        q = float(np.clip(wanted, self.action_space.low[0], self.action_space.high[0]))
        before = (self._obs(), self._episode.deviation(), self._episode.time)
        try:
            self._episode.step(q)
        except DivergedError as e:
            # The road left its physical domain (a density above jam, a negative speed): the
            # episode ends here, on the last physical state, charged its deviation until T.
            obs, deviation, time = before
            left = max(1, int(round((self.T - time) / self.dt)))
            self._started = False
            info = {"deviation": deviation, "outlet_flow": q, "clipped": q != wanted, "time": time, "reason": str(e)}
            return obs, -deviation * left, True, False, info
        self._actions.append(q)
        self._q = q
        deviation = self._episode.deviation()
        truncated = self._episode.time >= self.T - 1e-9 * self.T
        info = {"deviation": deviation, "outlet_flow": q, "clipped": q != wanted, "time": self._episode.time}
        return self._obs(), -deviation, False, truncated, info

    def render(self) -> Optional[np.ndarray]:
        """A frame (H, W, 3, uint8) of (rho - rho*)/rho* (blue) and (v - v*)/v* (red) over x and
        (q(L) - q*)/q* (the bar, full at the box's 20 %)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode: pass render_mode='rgb_array' to the constructor")
            return None
        rho, v = self._episode.fields()
        return _env.frame(rho / RHO_STAR - 1.0, v / V_STAR - 1.0, self._q / Q_STAR - 1.0, 0.2)

    def _snapshot(self) -> Any:
        return {"reset": self._reset_args, "actions": list(self._actions), "started": self._started}

    def _restore(self, snapshot: Any) -> None:
        a, noise_seed = snapshot["reset"]
        self._episode = self._new_episode(a, noise_seed)
        for q in snapshot["actions"]:
            self._episode.step(q)
        self._reset_args, self._actions, self._started = (a, noise_seed), list(snapshot["actions"]), snapshot["started"]
        self._q = self._actions[-1] if self._actions else Q_STAR

    def _clipped(self, q: float) -> np.ndarray:
        return np.array([np.clip(q, self.action_space.low[0], self.action_space.high[0])], dtype=np.float64)

    def open_loop_action(self) -> np.ndarray:
        """The equilibrium outflow q* (veh/s)."""
        return self._clipped(self._episode.open_loop_value())

    def backstepping_action(self) -> np.ndarray:
        """Backstepping with the state, clipped to the action box."""
        return self._clipped(self._episode.backstepping_value())

    def output_feedback_action(self) -> np.ndarray:
        """Backstepping on the estimate of an observer fed by the inlet's speed v(0, t)."""
        return self._clipped(self._episode.output_feedback_value())


def _amplitude(name: str, value: Any) -> float:
    a = _env.number(name, value)
    if not abs(a) < MAX_AMPLITUDE:
        raise ValueError(f"{name} must lie in (-1/3, 1/3) (the wave's top rho*(1 + |a|) below the jam density), got {a}")
    return a


ENV_ID = "backstep/TrafficARZ-v0"
if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID, entry_point="backstep.traffic:TrafficARZEnv", vector_entry_point="backstep.vector:TrafficARZVectorEnv"
    )
