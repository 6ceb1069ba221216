"""An irrigation canal reach on the nonlinear Saint-Venant equations as a Gymnasium
environment (needs ``pip install gymnasium``).

    H_t + Q_x = 0,   Q_t + (Q^2/H + g H^2/2)_x = g H S_b(x) - C_f V|V|,   V = Q/H,

per unit width, the reach of ``experiments/channel-saint-venant.toml`` (docs/nonlinear.md):
L = 2 km, the steady depth H*(x) falling from 2 m to 1.4 m at the discharge q = 3.54 m^2/s
(Froude number 0.40 to 0.68), C_f = 0.003, solved by backstep's finite volumes. The inflow
discharge q is held at x = 0; the action is the gate discharge Q(L) in m^2/s, clipped to
[0.8, 1.2] q, held over one step dt. The observation is the depth (m) and then the discharge
(m^2/s) at ``nodes`` points (default 51, dx = 40 m); the reward after each step is
``-(||H - H*|| / H* + ||Q - q|| / q)``, L2 norms on x/L in [0, 1]. An episode ends
(``truncated``) when the simulated time reaches T (default 2400 s in 9600 steps of 0.25 s; the
linearisation's finite time t_F is 1391 s).

The gate cannot pass more than the flow next to it carries subcritically: with the preset's
Froude number 0.68 at the gate that is about 1.045 q at equilibrium. A step that asks for more
(or that would leave subcritical flow, or a positive depth) ends the episode (``terminated``)
on the last physical state, with ``info["reason"]`` naming it and a reward of its deviation
times the steps left to T, as the traffic road does when it leaves its physical domain.

The initial state is the depth wave H*(1 + a sin(3 pi x / L)) at the discharge q, a = 0.1; with
``random_amplitude=(lo, hi)`` each reset draws a from the seeded generator. The baselines give
the action for the current state:

* :meth:`ChannelSaintVenantEnv.open_loop_action` -- the equilibrium discharge q;
* :meth:`ChannelSaintVenantEnv.backstepping_action` -- backstepping with the state (designed on
  the linearisation in the Riemann invariants), its U turned into a gate discharge;
* :meth:`ChannelSaintVenantEnv.output_feedback_action` -- backstepping on an observer fed by
  depth and velocity gauges at the inflow (R- = V - 2 sqrt(gH) at x = 0, with seeded noise
  ``sensor_noise``).

The gate discharge is held over the step, where the command line's default recomputes it at
every stage (``actuation = "continuous"``): held, the baselines' discharge can choke the gate
(see docs/python.md for how often they finish an episode). Registered as
``backstep/ChannelSaintVenant-v0``, with :func:`backstep.gym.make_vec` for K reaches in one
Rust call::

    import gymnasium as gym
    import backstep.gym
    env = gym.make("backstep/ChannelSaintVenant-v0")
"""

from typing import Any, Optional, Tuple

import gymnasium
import numpy as np

from backstep import _env
from backstep._outlet import OutletEnv

#: The preset's reach (``[model.saint_venant]`` of experiments/channel-saint-venant.toml).
G, C_F, LENGTH, H0, H1 = 9.81, 0.003, 2000.0, 2.0, 1.4
#: Its discharge per unit width, q = 0.4 sqrt(g h0) h0 (m^2/s).
Q_STAR = 0.4 * (G * H0) ** 0.5 * H0


class ChannelSaintVenantEnv(OutletEnv):
    """The nonlinear Saint-Venant reach with the gate discharge as the action (see the module).

    Args:
        T: episode length (s), at least one step dt.
        dt: control step (s), > 0.
        nodes: observation points (an integer >= 5).
        cells: finite volumes (an integer in 4..=100000).
        amplitude: relative amplitude a of the initial depth wave (the reach admits about
            -0.27 < a < 0.36 on 200 cells; beyond, the wave's trough is supercritical and the
            setting is refused).
        random_amplitude: a pair (low, high) of admitted amplitudes to draw a from at each reset.
        sensor_noise: the inflow gauges' noise (units of the inflow velocity), >= 0.
        render_mode: ``None`` or ``"rgb_array"``.
        delay, hold, saturation, rate_limit: the actuator between the action and the outlet
            (see :mod:`backstep._outlet`): the input delay (s), the hold period (s, a whole
            number of steps dt), the bound on the value's distance from the equilibrium and
            on its rate of change (the action's units, per s for the rate).
    """

    ACTION = "the gate discharge in m^2/s"
    VALUE = "gate_discharge"

    def __init__(
        self,
        T: float = 2400.0,
        dt: float = 0.25,
        nodes: int = 51,
        cells: int = 200,
        amplitude: float = 0.1,
        random_amplitude: Optional[Tuple[float, float]] = None,
        sensor_noise: float = 0.0,
        render_mode: Optional[str] = None,
        delay: float = 0.0,
        hold: float = 0.0,
        saturation: Optional[float] = None,
        rate_limit: Optional[float] = None,
    ) -> None:
        super().__init__()
        self._args = dict(
            T=T, dt=dt, nodes=nodes, cells=cells, amplitude=amplitude, random_amplitude=random_amplitude,
            sensor_noise=sensor_noise, render_mode=render_mode,
            delay=delay, hold=hold, saturation=saturation, rate_limit=rate_limit,
        )
        reach = {"g": G, "c_f": C_F, "length": LENGTH, "h0": H0, "h1": H1, "q": Q_STAR}
        self._setup(
            T=T, dt=dt, nodes=nodes, cells=cells, amplitude=amplitude, random_amplitude=random_amplitude,
            sensor_noise=sensor_noise, render_mode=render_mode,
            actuator=dict(delay=delay, hold=hold, saturation=saturation, rate_limit=rate_limit),
            model={"kind": "saint-venant", "saint_venant": reach}, box=(0.8 * Q_STAR, 1.2 * Q_STAR),
        )

    def _amplitude(self, name: str, value: Any) -> float:
        a = _env.number(name, value)
        if not abs(a) < 1.0:
            raise ValueError(f"{name} must lie in (-1, 1), got {a}")
        return a

    def open_loop_action(self) -> np.ndarray:
        """The equilibrium discharge q (m^2/s)."""
        return super().open_loop_action()

    def output_feedback_action(self) -> np.ndarray:
        """Backstepping on the estimate of an observer fed by the inflow's gauges."""
        return super().output_feedback_action()


ENV_ID = "backstep/ChannelSaintVenant-v0"
if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="backstep.channel:ChannelSaintVenantEnv",
        vector_entry_point="backstep.vector:ChannelSaintVenantVectorEnv",
    )
