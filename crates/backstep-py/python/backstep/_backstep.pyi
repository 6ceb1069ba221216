"""Type stubs of the native module ``backstep._backstep`` (re-exported by ``backstep``).

Every function reads its arguments through one conversion: an argument of the wrong type raises
``TypeError`` and one out of range ``ValueError``, each naming the argument, what it must be and
what was given (``n must be an integer ≥ 0, got 50.0 (a float)``). A config dict reads as the
TOML file of the same shape (NaN and inf included); its errors name the dotted key."""

import os
import sys
from typing import Any, Dict, List, Literal, Mapping, Optional, Sequence, Tuple, Union, overload

if sys.version_info >= (3, 11):
    from typing import NotRequired, TypedDict
else:  # pragma: no cover
    from typing_extensions import NotRequired, TypedDict

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
PathLike = Union[str, "os.PathLike[str]"]

__version__: str
CONTROLLERS: List[str]
"""The controller names: ``adaptive``, ``adaptive-neural``, ``exact``, ``open-loop``,
``output-feedback``."""
DEFAULT_MODEL_DIR: str
"""The bundled operator folder (``models/deeponet``)."""

class DivergedError(RuntimeError):
    """The closed loop diverged. ``args[0]`` is the message, ``args[1]`` the result dict of
    :func:`simulate` up to the last good sample (with ``diverged``: ``time``, ``reason``)."""

Config = Union[None, PathLike, Mapping[str, Any]]

class KernelResult(TypedDict):
    """What :func:`kernels` returns (the JSON keys of ``backstep kernel``)."""

    n: int
    xi: Array
    alpha_row: Array
    beta_row: Array
    alpha_max_abs: float
    beta_max_abs: float
    solve_seconds: float
    fallback: NotRequired[str]
    alpha: NotRequired[Array]
    beta: NotRequired[Array]

class ObserverGainsResult(TypedDict):
    """What :func:`observer_gains` returns (the JSON keys of ``backstep kernel --observer``)."""

    n: int
    sensor: str
    x: Array
    p1: Array
    p2: Array
    solve_seconds: float

class CanonicalFormResult(TypedDict):
    """What :func:`canonical_form` returns (the JSON keys of ``backstep kernel --canonical``)."""

    n: int
    x: Array
    theta: Array
    kappa: Array
    rho: float
    g: Array
    solve_seconds: float

class GuardReport(TypedDict):
    """The guard's summary in a guarded ``adaptive-neural`` run."""

    checks: int
    fallbacks: int
    domain_fallbacks: int
    max_discrepancy: float
    median_discrepancy: float
    n_coarse: int
    tolerance: float
    every: int

class ActuatorReport(TypedDict):
    """What the actuator did in a run (``summary.json``'s ``actuator``, docs/actuation.md):
    its settings and the fractions of the control steps t_k, k = 0..steps, it cut."""

    delay: float
    sensor_delay: float
    hold: float
    trigger: str
    saturated_fraction: float
    rate_limited_fraction: float
    events: int
    min_event_interval: Optional[float]

class Diverged(TypedDict):
    """Where a run that diverged stopped."""

    time: float
    reason: str

class SimulateResult(TypedDict):
    """What :func:`simulate` returns: the keys of ``summary.json`` and the trajectory."""

    controller: str
    gain_source: str
    n: int
    dt: float
    steps: int
    t_final: float
    horizon: float
    save_every: int
    scheme: str
    t: Array
    norm: Array
    u: Array
    final_norm: float
    actuator: ActuatorReport
    kernel_seconds_total: float
    wall_seconds: float
    run_seconds: float
    m_true: Union[Array, List[Union[float, str]]]
    config: Dict[str, Any]
    x: Array
    psi_norm: Array
    phi_norm: Array
    kernel_seconds: Array
    snapshot_t: Array
    psi: Array
    phi: Array
    evaluation_seconds: NotRequired[float]
    diagnostics: NotRequired[Dict[str, Any]]
    m_hat_final: NotRequired[Array]
    m_hat: NotRequired[Array]
    sensor: NotRequired[str]
    estimation_error: NotRequired[Array]
    estimator: NotRequired[str]
    rho_hat: NotRequired[Array]
    prediction_error: NotRequired[Array]
    theta_hat: NotRequired[Array]
    kappa_hat: NotRequired[Array]
    rho: NotRequired[float]
    theta: NotRequired[Array]
    kappa: NotRequired[Array]
    kernel_error_mean: NotRequired[float]
    kernel_error_integral: NotRequired[float]
    kernel_error: NotRequired[Array]
    model: NotRequired[str]
    guard: NotRequired[GuardReport]
    guard_discrepancy: NotRequired[Array]
    fallback: NotRequired[npt.NDArray[np.str_]]
    diverged: NotRequired[Diverged]
    growth_rate: NotRequired[float]
    growth_window: NotRequired[List[float]]

class NmKernelResult(TypedDict):
    """What :func:`kernels` returns for a ``config`` with an n + m ``[system]`` table (the
    JSON keys of ``backstep kernel --config FILE``); ``typing.cast`` the result to it."""

    design: str
    n: int
    states_right: int
    states_left: int
    xi: Array
    k_row: Array
    l_row: Array
    solve_seconds: float
    k: NotRequired[Array]
    l: NotRequired[Array]
    source: NotRequired[str]
    model: NotRequired[str]
    theta: NotRequired[Array]

class NmGuard(TypedDict):
    """``guard`` of :class:`NmSimulateResult` with ``gains="neural"`` (``guard`` of
    ``backstep simulate --gains neural``'s ``summary.json``): the operator folder, the member
    theta, whether the gains were checked against a coarse solve, the guard's report
    (``checks``, ``fallbacks``, ``domain_fallbacks``, ``max_discrepancy``, ...; when guarded),
    the relative L2 error of the gains used against the solver's on the run's grid and the
    seconds they took."""

    model: str
    theta: List[float]
    guarded: bool
    report: NotRequired[Dict[str, Any]]
    gains_error: float
    gains_seconds: float

class NmSimulateResult(TypedDict):
    """What :func:`simulate` returns for a ``config`` with an n + m ``[system]`` table (the
    keys of its ``summary.json`` and the snapshots); ``typing.cast`` the result to it."""

    controller: str
    n: int
    states_right: int
    states_left: int
    dt: float
    steps: int
    t: Array
    norm: Array
    U: Array
    convergence_time: Optional[float]
    t_F: float
    t_min: float
    kernel_seconds: float
    run_seconds: float
    system: Dict[str, Any]
    estimation_error: NotRequired[Array]
    x: Array
    snapshot_t: Array
    snapshot_u: Array
    snapshot_v: Array
    gains: str
    guard: NotRequired[NmGuard]

class DatasetResult(TypedDict):
    """What :func:`dataset` and :func:`merge_datasets` return."""

    m: Array
    alpha: Array
    beta: Array
    x: Array
    xi: Array
    config: Dict[str, Any]
    shard: Optional[str]
    first: int

def kernels(
    lam: Optional[float] = None,
    mu: Optional[float] = None,
    q: Optional[float] = None,
    m: Optional[Sequence[float]] = None,
    n: int = 50,
    full: bool = False,
    source: str = "numerical",
    model: Optional[PathLike] = None,
    config: Config = None,
    allow_extrapolation: bool = False,
) -> KernelResult:
    """Solve the kernels alpha, beta on N intervals, as ``backstep kernel`` does, for the
    plant (lam, mu, q, m) -- default the paper's (1, 1, 1, (0.4, 0.6, 1, 0.8)) -- or the
    ``[sim.plant]`` of ``config`` (an experiment TOML path, a mapping of the same shape, or a
    mapping of the plant table; coefficients may be expressions of x), each keyword
    overriding it.

    Returns the command's JSON keys: ``n``, ``xi`` (the grid, N+1), ``alpha_row``,
    ``beta_row`` (the gains alpha(1, xi_j), beta(1, xi_j)), ``alpha_max_abs``,
    ``beta_max_abs`` (over the triangle), ``solve_seconds``; with ``full=True`` also
    ``alpha``, ``beta`` as (N+1, N+1) arrays ``k[i, j] = k(x_i, xi_j)``, NaN above the
    diagonal (outside the triangle). ``source="neural"`` evaluates the trained operator in
    ``model`` (default: the bundled one); couplings outside its training box are refused
    unless ``allow_extrapolation=True`` (the numerical solver answers, ``fallback`` is
    ``"domain"``). Raises ``ValueError`` for bad input.

    A ``config`` with an n + m ``[system]`` table (a file such as
    ``experiments/nm-2plus2.toml``, or a mapping ``{"system": {"lambda": [...], "mu": [...],
    "sigma_pp": [[...]], ...}}``, numpy arrays allowed) solves that system's kernels K (m x n)
    and L (m x m) instead and returns :class:`NmKernelResult`: ``n``, ``states_right`` (n),
    ``states_left`` (m), ``xi`` (N+1), ``k_row`` (m, n, N+1) ``= K_il(1, xi_j)``, ``l_row``
    (m, m, N+1) ``= L_ij(1, xi_k)``, ``solve_seconds``; with ``full=True`` also ``k``
    (m, n, N+1, N+1) and ``l`` (m, m, N+1, N+1), ``k[i, l, a, b] = K_il(x_a, xi_b)``, NaN above
    the diagonal, of the ``[family]``'s design (classical without one). ``lam``, ``mu``,
    ``q``, ``m`` and ``allow_extrapolation`` are refused for one (``ValueError``, as are a
    shape that does not fit n, m and a field that does not read, each named).

    ``source="neural"`` for such a config (with a ``[family]`` table, as
    ``experiments/nm-family.toml``, or ``{"system": {...}, "family": {"low": ..., "high": ...,
    "theta": [...]}}``) evaluates the n + m gain operator in ``model`` (default the bundled
    ``nm-deeponet``) at the member ``[family] theta`` (default all 1), as ``backstep kernel
    --source neural`` does: the same keys (no ``full``) with ``source``, ``model`` and
    ``theta``. A theta outside the operator's box, an operator trained for another
    ``[system]`` or design, and a folder that does not reproduce its ``accuracy.json`` raise
    ``ValueError``; a missing folder ``FileNotFoundError``.
    """

def observer_gains(
    sensor: str = "anti-collocated",
    lam: Optional[float] = None,
    mu: Optional[float] = None,
    q: Optional[float] = None,
    m: Optional[Sequence[float]] = None,
    n: int = 50,
    config: Config = None,
    source: str = "numerical",
    model: Optional[PathLike] = None,
) -> ObserverGainsResult:
    """The output-injection gains p1(x_k), p2(x_k) of a boundary observer, as ``backstep
    kernel --observer`` prints them. ``sensor`` is ``"anti-collocated"`` (y0 = phi(0)) or
    ``"collocated"`` (y1 = psi(1)); the plant as for :func:`kernels`. ``source="neural"``
    evaluates the operator of the plant's dual (default models ``deeponet-observer``
    anti-collocated, ``deeponet`` collocated; constant coefficients)."""

def canonical_form(
    lam: Optional[float] = None,
    mu: Optional[float] = None,
    q: Optional[float] = None,
    m: Optional[Sequence[float]] = None,
    n: int = 50,
    config: Config = None,
) -> CanonicalFormResult:
    """The plant's observer canonical form, as ``backstep kernel --canonical`` prints it:
    ``theta``, ``kappa`` on the grid ``x``, the input gain ``rho`` and the control kernel ``g``
    of theta; the plant as for :func:`kernels` (constant coefficients, q != 0). These are what
    ``simulate("adaptive-output-feedback")`` estimates (docs/adaptive-output.md)."""

@overload
def simulate(
    controller: str = "adaptive",
    config: Union[None, PathLike, Mapping[str, Any]] = None,
    *,
    lam: Optional[float] = None,
    mu: Optional[float] = None,
    q: Optional[float] = None,
    m: Optional[Sequence[float]] = None,
    n: Optional[int] = None,
    dt: Optional[float] = None,
    t_final: Optional[float] = None,
    scheme: Optional[str] = None,
    max_steps: Optional[int] = None,
    model: Optional[PathLike] = None,
    snapshots: int = 200,
    guard: Optional[bool] = None,
    guard_every: Optional[int] = None,
    guard_n_coarse: Optional[int] = None,
    guard_tolerance: Optional[float] = None,
    gains: Optional[str] = None,
    allow_extrapolation: bool = False,
    full_diagnostics: bool = False,
    sensor: Optional[str] = None,
    sensor_noise: Optional[float] = None,
    seed: Optional[int] = None,
    save_every: Optional[int] = None,
    estimator: Optional[str] = None,
    plant: Optional[str] = None,
    amplitude: Optional[float] = None,
    reflection: Optional[float] = None,
    keep_reflection: Optional[float] = None,
    actuator: Optional[Mapping[str, Any]] = None,
    dry_run: Literal[False] = False,
) -> SimulateResult:
    """Run the closed loop as ``backstep simulate`` does, without writing files.

    ``plant="nonlinear"`` closes the loop on the PDE of the config's ``[model]``
    (``--plant nonlinear``, ``amplitude`` its initial wave); the result then adds
    ``deviation``, ``actuation``, ``field_t``, ``field_x`` and the two fields (``density``,
    ``speed`` or ``depth``, ``discharge``; snapshots x cells, in the summary's units).

    ``controller`` is one of :data:`CONTROLLERS`. ``config`` is an experiment TOML path
    (as ``--config``) or a dict of the same shape (``{"sim": {...}, "adaptive": {...}}``);
    missing values take the paper's. Keyword arguments override it as the command's flags
    do. The GIL is released during the run.

    Returns the ``summary.json`` keys -- ``controller``, ``gain_source``, ``n``, ``dt``,
    ``steps``, ``t_final``, ``scheme``, ``t``, ``norm`` (psi and phi L2 norms summed), ``u``,
    ``final_norm``, ``kernel_seconds_total``, ``wall_seconds``, ``run_seconds``, ``m_true``,
    ``m_hat_final`` (adaptive), ``evaluation_seconds``, ``kernel_error_mean``,
    ``kernel_error_integral``, ``model`` (neural), ``config`` -- and the trajectory:
    ``psi_norm``, ``phi_norm``, ``kernel_seconds``, ``m_hat`` (steps+1, 4; adaptive),
    ``kernel_error`` (neural), the grid ``x``, and ``snapshots`` states ``psi``, ``phi``
    (K, N+1) at the times ``snapshot_t`` (every steps/snapshots steps and the last).

    ``adaptive-neural`` runs the operator guarded, as the command line does (``[guard]`` in
    the config; ``guard=False`` for the operator alone, ``guard_every``, ``guard_n_coarse``,
    ``guard_tolerance``, ``allow_extrapolation`` as the ``--guard-*`` flags) and adds
    ``guard`` (``checks``, ``fallbacks``, ``domain_fallbacks``, ``max_discrepancy``,
    ``median_discrepancy``, ``n_coarse``, ``tolerance``, ``every``), the per-step arrays
    ``guard_discrepancy`` (NaN where not checked) and ``fallback`` (``"none"``, ``"check"``,
    ``"domain"``), and ``diagnostics`` (how the kernel error was sampled;
    ``full_diagnostics=True`` evaluates every step on the whole triangle).

    ``output-feedback`` applies the backstepping law to the state of a boundary observer
    (``[observer]`` in the config; ``sensor="anti-collocated"`` (default, y0 = phi(0)) or
    ``"collocated"`` (y1 = psi(1)), ``sensor_noise`` sigma and ``seed`` as the ``--sensor``,
    ``--sensor-noise``, ``--seed`` flags) and adds ``sensor`` and ``estimation_error``
    (||psi - psi_hat|| + ||phi - phi_hat|| at each time of ``t``).

    ``adaptive-output-feedback`` estimates the plant's canonical form (rho, theta, kappa) from
    y = phi(0) and U alone (``[adaptive_output]`` in the config; ``estimator="gradient"``
    (default) or ``"least-squares"`` as ``--estimator``; ``sensor_noise`` and ``seed`` as for
    output feedback) and adds ``estimator``, ``rho_hat`` and ``prediction_error`` (at each
    time of ``t``), ``theta_hat``, ``kappa_hat`` (final, on ``x``) and the true ``rho``,
    ``theta``, ``kappa``.

    ``reflection`` is the plant's proximal reflection rho, phi(1) = rho psi(1) + U
    (``--reflection``; ``exact``, ``proportional`` and ``open-loop``), ``keep_reflection`` the
    part the ``exact`` law keeps (``--keep-reflection``), and ``actuator`` a dict of the
    ``[actuator]`` table's keys between controller and plant (docs/actuation.md): ``delay``,
    ``hold``, ``saturation``, ``rate_limit``, ``sensor_delay`` (output feedback) and
    ``trigger`` (a dict of ``[actuator.trigger]``'s keys, or its ``kind``, ``"event"``), each
    given one replacing the config's (those of ``trigger`` one by one), as the ``--input-delay``,
    ``--hold``, ``--saturation``, ``--rate-limit``, ``--sensor-delay`` and ``--trigger`` flags
    do. The result's ``actuator`` (:class:`ActuatorReport`) says what it did, and
    ``growth_rate`` (over ``growth_window``) is the fitted slope of ln ``norm`` over the
    second half of the run.

    Raises ``ValueError`` for bad input, ``FileNotFoundError`` for a missing model and
    :class:`DivergedError` (carrying the partial result) if the run diverges.

    A ``config`` with an n + m ``[system]`` table (as for :func:`kernels`) runs that system
    with ``controller="exact"`` (the backstepping feedback, zero after t_F) or
    ``"open-loop"``, reading ``n`` (default 100), ``dt``, ``t_final`` (default 1.5 t_F),
    ``max_steps`` and ``snapshots``, and returns :class:`NmSimulateResult`: the keys of
    ``summary.json`` -- ``controller``, ``n``, ``states_right``, ``states_left``, ``dt``,
    ``steps``, ``t`` (S,), ``norm`` (S,), ``U`` (S, m), ``convergence_time`` (the first time
    from which the norm stays below 1e-3 of its initial value; ``None`` if never),
    ``t_F``, ``kernel_seconds``, ``run_seconds``, ``system`` -- and ``snapshot_u``
    (K, n, N+1), ``snapshot_v`` (K, m, N+1) at the times ``snapshot_t`` on the grid ``x``.
    The 2x2 keywords (``lam``, ``scheme``, ``guard_every``, ``sensor``, ...) are refused for
    one. The result's ``gains`` says where the feedback's gains came from: ``"numerical"``
    (the solver, default) or, with ``gains="neural"`` (``exact`` or ``minimum-time``), the
    n + m gain operator in ``model`` (default the bundled ``nm-deeponet``) at the member
    ``[family] theta``, guarded unless ``guard=False`` (``guard_n_coarse``,
    ``guard_tolerance``), as ``backstep simulate --gains neural`` runs; ``guard``
    (:class:`NmGuard`) then holds what its ``summary.json``'s ``guard`` does.

    ``dry_run=True`` makes every check of the arguments and the config (the limits on memory
    and work included) and returns ``None`` without running.
    """
@overload
def simulate(
    controller: str = "adaptive",
    config: Union[None, PathLike, Mapping[str, Any]] = None,
    *,
    lam: Optional[float] = None,
    mu: Optional[float] = None,
    q: Optional[float] = None,
    m: Optional[Sequence[float]] = None,
    n: Optional[int] = None,
    dt: Optional[float] = None,
    t_final: Optional[float] = None,
    scheme: Optional[str] = None,
    max_steps: Optional[int] = None,
    model: Optional[PathLike] = None,
    snapshots: int = 200,
    guard: Optional[bool] = None,
    guard_every: Optional[int] = None,
    guard_n_coarse: Optional[int] = None,
    guard_tolerance: Optional[float] = None,
    gains: Optional[str] = None,
    allow_extrapolation: bool = False,
    full_diagnostics: bool = False,
    sensor: Optional[str] = None,
    sensor_noise: Optional[float] = None,
    seed: Optional[int] = None,
    save_every: Optional[int] = None,
    estimator: Optional[str] = None,
    plant: Optional[str] = None,
    amplitude: Optional[float] = None,
    reflection: Optional[float] = None,
    keep_reflection: Optional[float] = None,
    actuator: Optional[Mapping[str, Any]] = None,
    dry_run: Literal[True],
) -> None: ...

class TableRow(TypedDict):
    """One row of :func:`table` (the keys of ``backstep table``'s ``table.json``). The
    ``*_seconds`` keys and ``speedup`` are timings of this machine."""

    dx: float
    n: int
    steps: int
    numerical_kernel_seconds: float
    neural_kernel_seconds: float
    speedup: float
    kernel_error_mean: float
    kernel_error_integral: float
    kernel_error_stride: int
    guard_checks: NotRequired[int]
    guard_fallbacks: NotRequired[int]
    guard_max_discrepancy: NotRequired[float]
    numerical_final_norm: float
    neural_final_norm: float
    numerical_m_hat_final: List[float]
    neural_m_hat_final: List[float]
    numerical_wall_seconds: float
    neural_wall_seconds: float

def table(
    dx: Sequence[float] = (0.02, 0.01),
    config: Config = None,
    model: Optional[PathLike] = None,
) -> List[TableRow]:
    """The paper's Table 1 on this machine, as ``backstep table --dx ...`` computes it,
    without writing files: for each grid spacing in ``dx`` (each 1/N; default 0.02 and 0.01),
    the adaptive run of ``config`` (as for :func:`simulate`) with numerical and with neural
    gains (the operator in ``model``, default the bundled one), side by side. Returns the rows
    of ``table.json``: kernel times, ``speedup``, the mean kernel error, the guard's counts
    (guarded runs), final norms and estimates, wall times. The same checks run first as for
    the command (every grid, the controllers' settings, the kernel work, the model); the GIL
    is released during the runs."""

@overload
def dataset(
    samples: int = 2000,
    n: int = 50,
    seed: int = 0,
    m_bar: float = 4.0,
    lam: Optional[float] = None,
    mu: Optional[float] = None,
    q: Optional[float] = None,
    shard: Union[None, str, Tuple[int, int]] = None,
    out: Optional[PathLike] = None,
    config: Config = None,
    *,
    dry_run: Literal[False] = False,
) -> DatasetResult:
    """Kernels for seeded couplings m uniform in [-m_bar, m_bar]^4, as ``backstep dataset``
    makes them (in parallel, GIL released): all ``samples``, or ``shard="I/N"`` (or the pair
    ``(I, N)``) of them
    (samples floor(I S/N) to floor((I+1) S/N) - 1, equal to those of the whole set). Written to
    ``out`` (safetensors) when given. ``config`` (as for :func:`kernels`) gives a plant
    family: its lambda(x), mu(x), q and shapes g are kept and m is replaced by the draws
    theta (m_i(x) = theta_i g_i(x)), as ``backstep dataset --config``.

    Returns ``m`` (S, 4), ``alpha``, ``beta`` (S, P) packed by rows (P = (N+1)(N+2)/2), the
    coordinates ``x``, ``xi`` (P), ``config``, ``shard`` (``"I/N"`` or None) and ``first``
    (the index of the first sample). ``dry_run=True`` makes every check of the arguments (the
    memory one of the shard included) and returns ``None`` without solving a kernel."""
@overload
def dataset(
    samples: int = 2000,
    n: int = 50,
    seed: int = 0,
    m_bar: float = 4.0,
    lam: Optional[float] = None,
    mu: Optional[float] = None,
    q: Optional[float] = None,
    shard: Union[None, str, Tuple[int, int]] = None,
    out: Optional[PathLike] = None,
    config: Config = None,
    *,
    dry_run: Literal[True],
) -> None: ...

def merge_datasets(files: Sequence[PathLike], out: Optional[PathLike] = None) -> DatasetResult:
    """Join data-set files (every shard of one data set once, any order) into the whole set,
    as ``backstep dataset merge`` does; written to ``out`` when given. Same keys as
    :func:`dataset`."""

def backstepping_u(alpha: npt.ArrayLike, beta: npt.ArrayLike, psi: npt.ArrayLike, phi: npt.ArrayLike) -> float:
    """The control law U = int alpha(1, xi) psi + int beta(1, xi) phi (trapezoidal rule,
    phi(1) = U solved exactly; ``phi[N]`` is not read). All arrays have length N+1."""

class KernelSolver:
    """The marching kernel solver for one known plant (lam, mu, q) on N intervals; reuse it
    for repeated solves (no allocation per call beyond the returned arrays)."""

    def __init__(self, n: int = 50, lam: float = 1.0, mu: float = 1.0, q: float = 1.0) -> None: ...
    @property
    def n(self) -> int:
        """Intervals N."""
    @property
    def xi(self) -> Array:
        """The grid xi_j = j/N."""
    def gains(self, m: Sequence[float]) -> Tuple[Array, Array]:
        """The gains (alpha(1, xi_j), beta(1, xi_j)) for couplings m, in O(N) memory."""
    def kernels(self, m: Sequence[float]) -> Tuple[Array, Array]:
        """Both kernels as (N+1, N+1) arrays, NaN above the diagonal."""
    def gains_batch(self, m: Array) -> Tuple[Array, Array]:
        """Gains for each row of an (S, 4) array: two (S, N+1) arrays, solved in parallel on
        the threads of the rayon pool (``RAYON_NUM_THREADS`` sets their number), each row the
        same bits as :meth:`gains`. Releases the GIL."""

class NeuralOperator:
    """A trained DeepONet from a model folder (default: the bundled ``models/deeponet``),
    evaluated on N intervals for the plant (lam, mu, q) it was trained for."""

    def __init__(
        self,
        model: Optional[PathLike] = None,
        n: int = 50,
        lam: float = 1.0,
        mu: float = 1.0,
        q: float = 1.0,
        allow_extrapolation: bool = False,
    ) -> None:
        """Couplings outside the operator's training box raise ``ValueError`` unless
        ``allow_extrapolation=True`` (then the operator is evaluated there, with a warning)."""
    @property
    def n(self) -> int:
        """Intervals N."""
    @property
    def model(self) -> str:
        """The model folder."""
    @property
    def info(self) -> Dict[str, Any]:
        """The model's saved configuration (``config.json``)."""
    def gains(self, m: Sequence[float]) -> Tuple[Array, Array]:
        """The operator's gains (alpha^(1, xi_j), beta^(1, xi_j))."""
    def kernels(self, m: Sequence[float]) -> Tuple[Array, Array]:
        """The operator's kernels as (N+1, N+1) arrays, NaN above the diagonal."""
    def gains_batch(self, m: Array) -> Tuple[Array, Array]:
        """Gains for each row of an (S, 4) array: two (S, N+1) arrays, solved in parallel on
        the threads of the rayon pool (``RAYON_NUM_THREADS`` sets their number), each row the
        same bits as :meth:`gains`. Releases the GIL."""

class NonlinearEpisode:
    """The PDE of an experiment's ``[model]`` (default: the traffic preset) stepped one
    control step at a time with the physical value at x = L, beside the baselines' values."""

    def __init__(
        self,
        config: Config = None,
        *,
        amplitude: Optional[float] = None,
        sensor_noise: Optional[float] = None,
        seed: Optional[int] = None,
    ) -> None: ...
    def step(self, value: float) -> None:
        """Hold ``value`` at x = L for one control step. A value the outlet cannot take (a
        negative outlet flow) raises ``ValueError``; a state that leaves the model's physical
        domain (a density above jam, a negative speed or depth) :class:`DivergedError`, naming
        the quantity."""
    def fields(self) -> Tuple[Array, Array]:
        """The two physical fields at the N + 1 grid points (SI)."""
    def x(self) -> Array:
        """The grid points (m)."""
    def equilibrium(self) -> Tuple[Array, Array]:
        """The equilibrium's two fields at the grid points (SI)."""
    def deviation(self) -> float:
        """The relative deviation from equilibrium."""
    @property
    def time(self) -> float: ...
    @property
    def dt(self) -> float: ...
    def open_loop_value(self) -> float: ...
    def backstepping_value(self) -> float: ...
    def output_feedback_value(self) -> float: ...

class Plant:
    """The plant (lam, mu, q, m) on N intervals, advanced one control step dt per
    :meth:`step` with phi(1) = U held over the step."""

    def __init__(
        self,
        lam: Optional[float] = None,
        mu: Optional[float] = None,
        q: Optional[float] = None,
        m: Optional[Sequence[float]] = None,
        n: int = 50,
        dt: float = 0.005,
        scheme: str = "characteristic",
        config: Config = None,
    ) -> None:
        """The paper's plant by default, or the ``[sim.plant]`` of ``config`` (coefficients
        that vary in x included), each keyword overriding it."""
    def reset(self, psi: npt.ArrayLike, phi: npt.ArrayLike) -> None:
        """Set the state on the grid (length N+1 each) and the time to 0."""
    def step(self, u: float) -> None:
        """Hold phi(1) = U over [t, t + dt] and advance. Releases the GIL."""
    @property
    def psi(self) -> Array:
        """psi(x_j), a copy."""
    @property
    def phi(self) -> Array:
        """phi(x_j), a copy."""
    @property
    def psi_norm(self) -> float:
        """The L2 norm of psi (trapezoidal rule)."""
    @property
    def phi_norm(self) -> float:
        """The L2 norm of phi (trapezoidal rule)."""
    @property
    def t(self) -> float:
        """Time since the last reset."""
    @property
    def n(self) -> int:
        """Intervals N."""
    @property
    def dt(self) -> float:
        """Control step."""
    @property
    def m(self) -> Union[Array, List[Union[float, str]]]:
        """The true couplings (a list with the expressions of a varying plant)."""
    @property
    def x(self) -> Array:
        """The grid x_j = j/N."""

class EpisodeBatch:
    """K episodes of the nonlinear plant of a config's ``[model]``, advanced together (the
    batch under :class:`backstep.vector.TrafficARZVectorEnv`); an observation row is the two
    fields at the N + 1 grid points, one after the other."""

    def __init__(self, config: Config, num_envs: int, *, sensor_noise: Optional[float] = None) -> None: ...
    def reset(self, index: Sequence[int], amplitude: Sequence[float], seed: Sequence[int], obs: Array) -> Array:
        """Start the episodes ``index`` (in parallel) from their waves and noise seeds, write
        their observations into those rows of ``obs`` (K x 2(N + 1)); their deviations."""
    def step(self, value: Sequence[float], active: Sequence[bool], obs: Array) -> Tuple[Tuple[Array, Array], List[Optional[str]]]:
        """Hold ``value[i]`` at x = L on every episode with ``active[i]`` for one control step
        (in parallel, GIL released), its observation into row i of ``obs``: ((deviation, time),
        reason), before the step and with the reason where the plant left its physical domain."""
    def open_loop_values(self) -> Array: ...
    def backstepping_values(self) -> Array: ...
    def output_feedback_values(self) -> Array: ...
    def __len__(self) -> int: ...

class PlantBatch:
    """K copies of :class:`Plant`, advanced together (the batch under
    :class:`backstep.vector.HyperbolicVectorEnv`)."""

    def __init__(
        self,
        num_envs: int,
        lam: Optional[float] = None,
        mu: Optional[float] = None,
        q: Optional[float] = None,
        m: Optional[Sequence[float]] = None,
        n: int = 50,
        dt: float = 0.005,
        scheme: str = "characteristic",
        config: Config = None,
    ) -> None: ...
    def reset(self, index: int, psi: npt.ArrayLike, phi: npt.ArrayLike) -> None:
        """Set plant ``index`` to the state on the grid (length N+1 each)."""
    def step(self, u: Sequence[float], active: Sequence[bool], state: Array) -> Tuple[Array, Array]:
        """Hold phi(1) = ``u[i]`` on every plant with ``active[i]`` for one control step (in
        parallel, GIL released), every state into ``state`` (K x 2 x (N + 1)): (||psi||, ||phi||)."""
    def __len__(self) -> int: ...
