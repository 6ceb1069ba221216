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

from typing import Any, Optional, Tuple

import gymnasium
import numpy as np

from backstep import _env
from backstep._outlet import MAX_CELLS, OutletEnv  # noqa: F401 (MAX_CELLS: part of this module)

RHO_STAR = 0.12
V_STAR = 10.0
Q_STAR = RHO_STAR * V_STAR
#: The initial wave's largest relative amplitude: rho*(1 + a) stays below the jam density.
MAX_AMPLITUDE = 1 / 3
#: PDEControlGym's resolution of the road (its traffic environment's 51 nodes), for ``cells=``.
PDECONTROLGYM_CELLS = 51


class TrafficARZEnv(OutletEnv):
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
        delay, hold, saturation, rate_limit: the actuator between the action and the outlet
            (see :mod:`backstep._outlet`): the input delay (s), the hold period (s, a whole
            number of steps dt), the bound on the value's distance from the equilibrium and
            on its rate of change (the action's units, per s for the rate).
    """

    ACTION = "the outlet flow in veh/s"
    VALUE = "outlet_flow"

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
        delay: float = 0.0,
        hold: float = 0.0,
        saturation: Optional[float] = None,
        rate_limit: Optional[float] = None,
    ) -> None:
        super().__init__()
        self._args = dict(
            T=T, dt=dt, nodes=nodes, cells=cells, amplitude=amplitude, random_amplitude=random_amplitude,
            sensor_noise=sensor_noise, tau=tau, render_mode=render_mode,
            delay=delay, hold=hold, saturation=saturation, rate_limit=rate_limit,
        )
        tau = _env.number("tau", tau, positive=True)
        self._setup(
            T=T, dt=dt, nodes=nodes, cells=cells, amplitude=amplitude, random_amplitude=random_amplitude,
            sensor_noise=sensor_noise, render_mode=render_mode,
            actuator=dict(delay=delay, hold=hold, saturation=saturation, rate_limit=rate_limit),
            model={"kind": "arz", "arz": {"tau": tau}}, box=(0.8 * Q_STAR, 1.2 * Q_STAR),
        )

    def _amplitude(self, name: str, value: Any) -> float:
        return _amplitude(name, value)

    def _relative(self) -> Tuple[np.ndarray, np.ndarray, float]:
        rho, v = self._episode.fields()
        return rho / RHO_STAR - 1.0, v / V_STAR - 1.0, self._value / Q_STAR - 1.0

    def open_loop_action(self) -> np.ndarray:
        """The equilibrium outflow q* (veh/s)."""
        return super().open_loop_action()

    def output_feedback_action(self) -> np.ndarray:
        """Backstepping on the estimate of an observer fed by the inlet's speed v(0, t)."""
        return super().output_feedback_action()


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
