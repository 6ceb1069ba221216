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
