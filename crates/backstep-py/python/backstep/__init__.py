"""backstep: backstepping boundary control of 2x2 linear hyperbolic PDEs from Python.

    psi_t + lam psi_x = m1 psi + m2 phi,   psi(0, t) = q phi(0, t)
    phi_t - mu  phi_x = m3 psi + m4 phi,   phi(1, t) = U(t)

The functions are a front end of the Rust library the ``backstep`` command line is built
on (the same runs, checks, messages and numbers):

* :func:`kernels` -- the gain kernels alpha, beta (``backstep kernel``), for constant or
  x-dependent coefficients (``config=``);
* :func:`observer_gains` -- the output-injection gains of a boundary observer
  (``backstep kernel --observer``);
* :func:`canonical_form` -- the observer canonical form theta, kappa, rho and its control
  kernel g (``backstep kernel --canonical``), what adaptive output feedback estimates;
* :func:`simulate` -- a closed-loop run (``backstep simulate``);
* n + m systems (n right-going, m left-going states): :func:`kernels` and :func:`simulate`
  with a ``config`` holding a ``[system]`` table (``experiments/nm-2plus2.toml`` or
  ``{"system": {...}}``) return the command line's keys for one, as numpy arrays
  (``k_row`` (m, n, N+1), ``l_row`` (m, m, N+1); ``t``, ``norm``, ``U`` (S, m));
* :func:`table` -- the paper's Table 1 on this machine, numerical against neural gains
  (the rows of ``backstep table``'s ``table.json``);
* :class:`KernelSolver` -- the marching solver, reused across calls;
* :class:`NeuralOperator` -- a trained DeepONet (default: the bundled model);
* :func:`dataset`, :func:`merge_datasets` -- the operator's training data, whole or in
  shards (``backstep dataset [--shard I/N]``, ``backstep dataset merge``);
* :class:`Plant` and :func:`backstepping_u` -- the plant stepped with a given U, and the
  control law;
* :class:`NonlinearEpisode` -- a nonlinear plant (traffic, channel) stepped with the
  physical value at its outlet, beside the baselines' actions;
* :mod:`backstep.gym` -- the plant as a Gymnasium environment, and
  :mod:`backstep.traffic` the nonlinear ARZ road (``backstep/TrafficARZ-v0``), and
  :mod:`backstep.vector` K of either stepped in one Rust call (``backstep.gym.make_vec``) (need
  ``gymnasium``);
* :mod:`backstep.scale` -- data sets, sweeps and environment rollouts as Ray tasks (needs
  ``ray``: ``pip install "backstep-pde[ray]"``).

Bad input raises ``ValueError`` with the command line's one-line message, an argument of the
wrong type ``TypeError`` (both naming the argument, what it must be and what was given); a
missing model ``FileNotFoundError``; a diverged run :class:`DivergedError`. Long calls release the GIL, so
threads run in parallel.
"""

from backstep._backstep import (
    CONTROLLERS,
    DEFAULT_MODEL_DIR,
    DivergedError,
    KernelSolver,
    NeuralOperator,
    NonlinearEpisode,
    Plant,
    __version__,
    backstepping_u,
    canonical_form,
    dataset,
    kernels,
    merge_datasets,
    observer_gains,
    simulate,
    table,
)

__all__ = [
    "CONTROLLERS",
    "DEFAULT_MODEL_DIR",
    "DivergedError",
    "KernelSolver",
    "NeuralOperator",
    "NonlinearEpisode",
    "Plant",
    "__version__",
    "backstepping_u",
    "canonical_form",
    "dataset",
    "kernels",
    "merge_datasets",
    "observer_gains",
    "simulate",
    "table",
]
