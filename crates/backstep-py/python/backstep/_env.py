"""What the Gymnasium environments share: the checks of their arguments and of an action,
the guard against a step before reset, pickling by rebuilding, and the rendered frame."""

import math
from typing import Any, Dict, Optional, Tuple

import gymnasium
import numpy as np


def number(name: str, value: Any, *, positive: bool = False, non_negative: bool = False) -> float:
    """``value`` as a finite float, refused with its name when it is not a number, not finite
    or out of range (``positive``: > 0, ``non_negative``: >= 0)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    if positive and not v > 0:
        raise ValueError(f"{name} must be > 0, got {v}")
    if non_negative and not v >= 0:
        raise ValueError(f"{name} must be >= 0, got {v}")
    return v


def integer(name: str, value: Any, low: int) -> int:
    """``value`` as an int >= ``low``, refused with its name when it is not an integer (5.5, a
    string, a bool) or too small."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer >= {low}, got {value!r} ({type(value).__name__})")
    if value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value}")
    return int(value)


def render_mode(mode: Optional[str], metadata: Dict[str, Any]) -> Optional[str]:
    """``None`` or one of ``metadata["render_modes"]``."""
    modes = metadata["render_modes"]
    if mode is not None and mode not in modes:
        raise ValueError(f"unknown render_mode {mode!r}: use None or one of {', '.join(map(repr, modes))}")
    return mode


def action_value(action: Any, space: gymnasium.spaces.Box, what: str) -> float:
    """The one number of an action of the space's shape (1,), refused unless it is exactly that
    shape and finite: an action of another shape, an empty one, None or NaN is a
    ``ValueError`` that says what the action must be."""
    must = f"the action must be an array of shape {space.shape} ({what})"
    if action is None:
        raise ValueError(f"{must}, got None")
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{must}, got {action!r}") from None
    if a.shape != space.shape:
        raise ValueError(f"{must}, got shape {a.shape}")
    v = float(a.reshape(-1)[0])
    if not math.isfinite(v):
        raise ValueError(f"{must} and finite, got {v}")
    return v


def require_reset(started: bool) -> None:
    """Refuse a step before the first reset, as Gymnasium's order checker does."""
    if not started:
        raise gymnasium.error.ResetNeeded("call reset() before step()")


class Rebuilt:
    """Pickling for an environment on Rust objects that do not pickle: the constructor's
    arguments (``self._args``), what :meth:`_snapshot` returns and the seeded generator; on
    unpickling ``__init__`` runs again and :meth:`_restore` puts the episode back."""

    _args: Dict[str, Any]

    def _snapshot(self) -> Any:
        raise NotImplementedError

    def _restore(self, snapshot: Any) -> None:
        raise NotImplementedError

    def __getstate__(self) -> Dict[str, Any]:
        rng = getattr(self, "_np_random", None)
        return {"args": self._args, "snapshot": self._snapshot(), "rng": rng}

    def __setstate__(self, state: Dict[str, Any]) -> None:
        self.__init__(**state["args"])  # type: ignore[misc]
        self._restore(state["snapshot"])
        if state["rng"] is not None:
            self._np_random = state["rng"]


def frame(a: np.ndarray, b: np.ndarray, u: float, u_max: float, height: int = 240, width: int = 400) -> np.ndarray:
    """Two fields over x as lines on a white canvas (``a`` blue, ``b`` red, a shared symmetric
    vertical scale) and ``u`` as a green bar at the right, full height at ``u_max``."""
    img = np.full((height, width, 3), 255, dtype=np.uint8)
    plot_w = width - 40
    scale = max(float(np.max(np.abs(np.nan_to_num(np.concatenate([a, b]))))), 1e-12)
    mid = height // 2
    img[mid, :plot_w] = (200, 200, 200)
    cols = np.arange(plot_w)
    x = np.linspace(0.0, 1.0, len(a))
    for f, colour in ((a, (31, 119, 180)), (b, (214, 39, 40))):
        y = np.interp(cols / (plot_w - 1), x, np.nan_to_num(f))
        rows = np.clip(mid - np.round(y / scale * (mid - 8)).astype(int), 0, height - 1)
        for dr in (-1, 0, 1):
            img[np.clip(rows + dr, 0, height - 1), cols] = colour
    bar = int(np.clip(abs(u) / max(u_max, 1e-12), 0.0, 1.0) * (mid - 8))
    lo, hi = (mid - bar, mid) if u >= 0 else (mid, mid + bar)
    img[lo:hi + 1, plot_w + 10:plot_w + 30] = (44, 160, 44)
    return img


def pair(name: str, value: Any) -> Tuple[float, float]:
    """A pair (low, high) of finite numbers with low <= high."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise TypeError(f"{name} must be a pair (low, high) of numbers, got {value!r}")
    lo, hi = (number(f"{name}[{i}]", v) for i, v in enumerate(value))
    if lo > hi:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    return lo, hi


#: Relative distance from a whole number of steps under which delay/dt or hold/dt counts as
#: whole (as in the closed loop's actuator).
WHOLE = 1e-9


class Actuator:
    """The closed loop's ``[actuator]`` (docs/actuation.md) between the action and the plant,
    on the environment's control grid t_k = k dt, for ``num`` plants at once. The command's
    deviation from ``rest`` goes through four stages, in this order: the delay line
    (``delay`` seconds; between grid points the linear interpolation of the two neighbouring
    commands; ``rest`` before the first step), the zero-order hold (``hold`` seconds, a whole
    number of steps dt: the held value is updated at the multiples of ``hold`` and kept
    between), the rate limit (``rate_limit`` per second: a step of at most ``rate_limit * dt``
    from what reached the plant at the previous step, starting from ``rest``) and the
    saturation (``saturation``: at most that far from ``rest``). With ``rest = 0`` these are
    the bits of ``simulate(actuator={...})``'s actuator."""

    def __init__(
        self,
        dt: float,
        *,
        delay: Any = 0.0,
        hold: Any = 0.0,
        saturation: Any = None,
        rate_limit: Any = None,
        rest: float = 0.0,
        num: int = 1,
    ) -> None:
        self.delay = number("delay", delay, non_negative=True)
        self.hold = number("hold", hold, non_negative=True)
        self.saturation = None if saturation is None else number("saturation", saturation, positive=True)
        self.rate_limit = None if rate_limit is None else number("rate_limit", rate_limit, positive=True)
        steps = self.delay / dt
        if steps > 1e8:
            raise ValueError(f"delay must be at most 1e8 steps dt = {dt}, got {self.delay}")
        whole, fraction = math.floor(steps), steps - math.floor(steps)
        if fraction < WHOLE * max(steps, 1.0):
            fraction = 0.0
        elif 1.0 - fraction < WHOLE * max(steps, 1.0):
            whole, fraction = whole + 1, 0.0
        self._whole, self._fraction = int(whole), fraction
        self.period = 1
        if self.hold != 0.0:
            steps = self.hold / dt
            period = round(steps)
            if steps < 1.0 - WHOLE:
                raise ValueError(f"hold must be at least one step dt = {dt} (0: no hold), got {self.hold}")
            if period > 1e8 or abs(steps - period) > WHOLE * max(steps, 1.0):
                raise ValueError(f"hold must be a whole number of steps dt = {dt} (at most 1e8), got {self.hold}")
            self.period = int(period)
        self._rate_step = None if self.rate_limit is None else self.rate_limit * dt
        self.dt, self.rest, self.num = dt, float(rest), num
        self._past = np.zeros((num, self._whole + 2))
        self._held = np.zeros(num)
        self._last = np.zeros(num)
        self._k = np.zeros(num, dtype=np.int64)

    def batch(self, num: int) -> "Actuator":
        """The same actuator for ``num`` plants, at rest."""
        return Actuator(
            self.dt, delay=self.delay, hold=self.hold, saturation=self.saturation,
            rate_limit=self.rate_limit, rest=self.rest, num=num,
        )

    @property
    def ideal(self) -> bool:
        """Whether the command reaches the plant at once and unchanged."""
        return self.delay == 0.0 and self.period == 1 and self.saturation is None and self.rate_limit is None

    def reset(self, rows: Any = slice(None)) -> None:
        """Put ``rows`` (default all) back to rest, as before their first step."""
        self._past[rows] = 0.0
        self._held[rows] = 0.0
        self._last[rows] = 0.0
        self._k[rows] = 0

    def push(self, command: np.ndarray, rows: Any = slice(None)) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance ``rows`` (default all) by one step with the commands ``command`` (one per
        row of ``rows``) and return what reaches their plants over the step, and whether the
        saturation and the rate limit cut it there."""
        d = np.asarray(command, dtype=np.float64) - self.rest
        past = self._past[rows]
        past[:, :-1] = past[:, 1:].copy()
        past[:, -1] = d
        self._past[rows] = past
        last = past.shape[1] - 1
        now = past[:, last - self._whole]
        v = now if self._fraction == 0.0 else (1.0 - self._fraction) * now + self._fraction * past[:, last - 1 - self._whole]
        k = self._k[rows]
        held = np.where(k % self.period == 0, v, self._held[rows])
        self._held[rows] = held
        s = held
        saturated = np.zeros(s.shape, dtype=np.bool_)
        if self.saturation is not None:
            saturated = np.abs(s) > self.saturation
            s = np.where(saturated, np.copysign(self.saturation, s), s)
        limited = np.zeros(s.shape, dtype=np.bool_)
        if self._rate_step is not None:
            before = self._last[rows]
            change = s - before
            limited = np.abs(change) > self._rate_step
            s = np.where(limited, before + np.copysign(self._rate_step, change), s)
        self._last[rows] = s
        self._k[rows] = k + 1
        return s + self.rest, saturated, limited
