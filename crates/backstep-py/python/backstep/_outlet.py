"""What the nonlinear environments share (the traffic road, the channel): a plant of an
experiment's ``[model]`` whose action is the physical value held at its outlet x = L over one
step dt, its observation the two physical fields at ``nodes`` points, its reward the relative
deviation -(||a - a*|| / a* + ||b - b*|| / b*) after the step, truncated at T; a step that
would leave the plant's physical domain ends the episode (``terminated``) on the last
physical state, charged its deviation for every step left to T, with ``info["reason"]``.

The options ``delay``, ``hold``, ``saturation`` and ``rate_limit`` put the closed loop's
actuator (docs/actuation.md) between the action (clipped to its box) and the outlet, in
physical units around the equilibrium value q*: the value asked at step k acts ``delay``
seconds later (q* before the first action; linear between steps when not a whole number of
dt), is updated only at the multiples of ``hold`` seconds (a whole number of steps dt) and
held between, moves by at most ``rate_limit`` units per second and stays within
``saturation`` of q*. ``info`` then holds what reached the outlet under the value's key,
``info["command"]`` the action (clipped to the box) and ``info["saturated"]``,
``info["rate_limited"]`` whether those bounds cut it."""

import copy
from typing import Any, Dict, List, Optional, Tuple

import gymnasium
import numpy as np
from gymnasium import spaces

from backstep import _env
from backstep._backstep import DivergedError, NonlinearEpisode, simulate

#: The most finite volumes.
MAX_CELLS = 100_000
#: The refusal of a gate discharge that no subcritical depth at the gate carries.
CHOKED = "invalid parameter gate discharge"


def physical_end(e: Exception) -> bool:
    """Whether ``e``, raised by a step, says the plant left its physical domain: a diverged
    state (a density above jam, a negative depth) or a gate discharge beyond what the flow at
    the gate can carry subcritically."""
    return isinstance(e, DivergedError) or (isinstance(e, ValueError) and str(e).startswith(CHOKED))


class OutletEnv(_env.Rebuilt, gymnasium.Env):
    """The base of :class:`backstep.traffic.TrafficARZEnv` and
    :class:`backstep.channel.ChannelSaintVenantEnv` (see the module). A subclass's constructor
    stores its arguments in ``self._args`` and calls :meth:`_setup`."""

    metadata: Dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 4}
    #: The action, for messages.
    ACTION = "the outlet value"

    def _setup(
        self,
        *,
        T: Any,
        dt: Any,
        nodes: Any,
        cells: Any,
        amplitude: Any,
        random_amplitude: Any,
        sensor_noise: Any,
        render_mode: Any,
        actuator: Dict[str, Any],
        model: Dict[str, Any],
        box: Tuple[float, float],
    ) -> None:
        self.dt = _env.number("dt", dt, positive=True)
        self.T = _env.number("T", T)
        if self.T < self.dt:
            raise ValueError(f"T must be at least one step dt = {self.dt}, got {self.T}")
        self.nodes = _env.integer("nodes", nodes, 5)
        cells = _env.integer("cells", cells, 4)
        if cells > MAX_CELLS:
            raise ValueError(f"cells must be an integer <= {MAX_CELLS}, got {cells}")
        self.amplitude = self._amplitude("amplitude", amplitude)
        if random_amplitude is not None:
            lo, hi = _env.pair("random_amplitude", random_amplitude)
            self._amplitude("random_amplitude[0]", lo)
            self._amplitude("random_amplitude[1]", hi)
            random_amplitude = (lo, hi)
        self.random_amplitude = random_amplitude
        self.sensor_noise = _env.number("sensor_noise", sensor_noise, non_negative=True)
        self.render_mode = _env.render_mode(render_mode, self.metadata)
        self._config: Dict[str, Any] = {
            "sim": {"n": self.nodes - 1, "dt": self.dt, "t_final": self.T},
            "model": {"cells": cells, **model},
        }
        self.action_space = spaces.Box(box[0], box[1], shape=(1,), dtype=np.float64)
        self.observation_space = spaces.Box(0.0, np.inf, shape=(2 * self.nodes,), dtype=np.float64)
        # Built here so that a bad setting fails at construction (the work of an episode
        # checked as for a run of the same plant); reset() starts the episode.
        simulate("open-loop", config=self._config, plant="nonlinear", snapshots=0, dry_run=True)
        self._episode = self._new_episode(self.amplitude, 0)
        if random_amplitude is not None:
            for a in random_amplitude:
                self._new_episode(a, 0)  # both ends of the draw admitted by the plant
        self._reset_args: Tuple[float, int] = (self.amplitude, 0)
        self._actions: List[float] = []
        self._started = False
        self._value = self._episode.open_loop_value()
        self.actuator = _env.Actuator(self.dt, rest=self._value, **actuator)

    def _amplitude(self, name: str, value: Any) -> float:
        """The relative amplitude of the initial wave, checked."""
        raise NotImplementedError

    def _new_episode(self, amplitude: float, seed: int) -> NonlinearEpisode:
        return NonlinearEpisode(self._config, amplitude=amplitude, sensor_noise=self.sensor_noise, seed=seed)

    def _obs(self) -> np.ndarray:
        a, b = self._episode.fields()
        return np.concatenate([a, b]).astype(np.float64)

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Start an episode from the wave of amplitude ``options["amplitude"]``, else one drawn
        from ``random_amplitude``, else ``amplitude``."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"amplitude"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}: use amplitude")
        if "amplitude" in options:
            a = self._amplitude("reset option amplitude", options["amplitude"])
        elif self.random_amplitude is not None:
            a = float(self.np_random.uniform(*self.random_amplitude))
        else:
            a = self.amplitude
        noise_seed = int(self.np_random.integers(0, 2**63))
        self._episode = self._new_episode(a, noise_seed)
        self._reset_args, self._actions, self._started = (a, noise_seed), [], True
        self._value = self._episode.open_loop_value()
        self.actuator.reset()
        return self._obs(), {"amplitude": a, "deviation": self._episode.deviation()}

    def step(self, action: np.ndarray) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """Hold the outlet value ``action`` (clipped to the box, then through the actuator)
        over one step dt."""
        _env.require_reset(self._started)
        wanted = _env.action_value(action, self.action_space, self.ACTION)
        command = float(np.clip(wanted, self.action_space.low[0], self.action_space.high[0]))
        value, actuated = command, {}
        if not self.actuator.ideal:
            applied, saturated, limited = self.actuator.push(np.array([command]))
            value = float(applied[0])
            actuated = {"command": command, "saturated": bool(saturated[0]), "rate_limited": bool(limited[0])}
        before = (self._obs(), self._episode.deviation(), self._episode.time)
        try:
            self._episode.step(value)
        except (DivergedError, ValueError) as e:
            if not physical_end(e):
                raise
            # The plant left its physical domain: the episode ends here, on the last physical
            # state, charged its deviation until T.
            obs, deviation, time = before
            left = max(1, int(round((self.T - time) / self.dt)))
            self._started = False
            info = {"deviation": deviation, self.VALUE: value, "clipped": command != wanted, "time": time, "reason": str(e), **actuated}
            return obs, -deviation * left, True, False, info
        self._actions.append(value)
        self._value = value
        deviation = self._episode.deviation()
        truncated = self._episode.time >= self.T - 1e-9 * self.T
        info = {"deviation": deviation, self.VALUE: value, "clipped": command != wanted, "time": self._episode.time, **actuated}
        return self._obs(), -deviation, False, truncated, info

    #: The info key of the value held at the outlet.
    VALUE = "outlet_value"

    def _relative(self) -> Tuple[np.ndarray, np.ndarray, float]:
        """The two fields' and the outlet value's relative deviations, for the frame."""
        a, b = self._episode.fields()
        a_star, b_star = self._episode.equilibrium()
        q_star = self._episode.open_loop_value()
        return a / a_star - 1.0, b / b_star - 1.0, self._value / q_star - 1.0

    def render(self) -> Optional[np.ndarray]:
        """A frame (H, W, 3, uint8) of the two fields' relative deviations (blue, red) over x
        and the outlet value's (the bar, full at the box's edge)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode: pass render_mode='rgb_array' to the constructor")
            return None
        a, b, u = self._relative()
        edge = float(self.action_space.high[0]) / self._episode.open_loop_value() - 1.0
        return _env.frame(a, b, u, edge)

    def _snapshot(self) -> Any:
        return {"reset": self._reset_args, "actions": list(self._actions), "started": self._started, "actuator": self.actuator}

    def _restore(self, snapshot: Any) -> None:
        a, noise_seed = snapshot["reset"]
        self._episode = self._new_episode(a, noise_seed)
        for value in snapshot["actions"]:
            self._episode.step(value)
        self._reset_args, self._actions, self._started = (a, noise_seed), list(snapshot["actions"]), snapshot["started"]
        self._value = self._actions[-1] if self._actions else self._episode.open_loop_value()
        self.actuator = copy.deepcopy(snapshot["actuator"])

    def _clipped(self, value: float) -> np.ndarray:
        return np.array([np.clip(value, self.action_space.low[0], self.action_space.high[0])], dtype=np.float64)

    def open_loop_action(self) -> np.ndarray:
        """The equilibrium outflow."""
        return self._clipped(self._episode.open_loop_value())

    def backstepping_action(self) -> np.ndarray:
        """Backstepping with the state, clipped to the action box."""
        return self._clipped(self._episode.backstepping_value())

    def output_feedback_action(self) -> np.ndarray:
        """Backstepping on the estimate of an observer fed by the boundary sensor."""
        return self._clipped(self._episode.output_feedback_value())
