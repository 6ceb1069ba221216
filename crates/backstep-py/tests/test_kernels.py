"""Kernels: the command line's numbers exactly, the m2 = 0 closed form at second order, and
the reusable solver and operator agreeing with the one-shot function."""

import math

import numpy as np
import pytest

import backstep
from conftest import reference


def lower(rows):
    """Rows of a triangle (row i has i+1 entries) as (N+1, N+1) with NaN above the diagonal."""
    n = len(rows) - 1
    a = np.full((n + 1, n + 1), np.nan)
    for i, r in enumerate(rows):
        a[i, : i + 1] = r
    return a


@pytest.mark.parametrize(
    "file, args",
    [
        ("kernel_paper_n20_full.json", dict(m=[0.4, 0.6, 1.0, 0.8], n=20, full=True)),
        ("kernel_n30.json", dict(lam=2, mu=0.5, q=-0.7, m=[-3, 3.5, -2, 1], n=30)),
        ("kernel_neural_n40.json", dict(m=[1, -2, 0.5, 3], n=40, source="neural")),
    ],
)
def test_kernels_equal_the_command_lines(file, args):
    ref = reference(file)
    k = backstep.kernels(**args)
    assert k["n"] == ref["n"]
    for key in ("xi", "alpha_row", "beta_row"):
        assert k[key].dtype == np.float64
        np.testing.assert_array_equal(k[key], ref[key], err_msg=key)
    assert k["alpha_max_abs"] == ref["alpha_max_abs"]
    assert k["beta_max_abs"] == ref["beta_max_abs"]
    assert ("alpha" in k) == args.get("full", False)
    if "alpha" in ref:
        np.testing.assert_array_equal(k["alpha"], lower(ref["alpha"]))
        np.testing.assert_array_equal(k["beta"], lower(ref["beta"]))


def closed_form_alpha(lam, mu, q, m, x, xi):
    """alpha(x, xi) = -m3/(lam+mu) exp(gamma (x - xi)) for m2 = 0,
    gamma = (m1 - m4 + m3 q lam/mu)/(lam + mu)."""
    gamma = (m[0] - m[3] + m[2] * q * lam / mu) / (lam + mu)
    return -m[2] / (lam + mu) * np.exp(gamma * (x - xi))


@pytest.mark.parametrize("plant", [(1, 1, 1, (0.4, 0, 1, 0.8)), (2, 0.5, -0.7, (-3, 0, -2, 1))])
def test_kernels_converge_at_second_order_or_better_to_the_closed_form(plant):
    # Third order here: λ/μ = 1 and 4 put every characteristic foot on a node, and the rule
    # along the characteristics is third order (docs/numerics.md); second order otherwise.
    lam, mu, q, m = plant
    errors = []
    for n in (20, 40, 80, 160):
        k = backstep.kernels(lam, mu, q, list(m), n, full=True)
        x = np.linspace(0, 1, n + 1)
        X, XI = np.meshgrid(x, x, indexing="ij")
        inside = XI <= X
        alpha = closed_form_alpha(lam, mu, q, m, X, XI)
        errors.append(np.max(np.abs(k["alpha"][inside] - alpha[inside])))
        beta = q * lam / mu * alpha
        errors[-1] = max(errors[-1], np.max(np.abs(k["beta"][inside] - beta[inside])))
        assert np.all(np.isnan(k["alpha"][~inside]))
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(3)]
    assert all(2.8 < p < 3.2 for p in orders), (errors, orders)


def test_the_solver_object_gives_the_functions_values():
    solver = backstep.KernelSolver(30, lam=2, mu=0.5, q=-0.7)
    ref = reference("kernel_n30.json")
    m = [-3, 3.5, -2, 1]
    for _ in range(3):
        alpha, beta = solver.gains(m)
        np.testing.assert_array_equal(alpha, ref["alpha_row"])
        np.testing.assert_array_equal(beta, ref["beta_row"])
    a, b = solver.kernels(m)
    np.testing.assert_array_equal(a[-1], ref["alpha_row"])
    np.testing.assert_array_equal(b[-1], ref["beta_row"])
    np.testing.assert_array_equal(solver.xi, ref["xi"])
    ms = np.array([m, [0.4, 0.6, 1.0, 0.8], [0.0, 0.0, 0.0, 0.0]])
    batch_a, batch_b = solver.gains_batch(ms)
    assert batch_a.shape == (3, 31)
    for row, mi in enumerate(ms):
        ga, gb = solver.gains(list(mi))
        np.testing.assert_array_equal(batch_a[row], ga)
        np.testing.assert_array_equal(batch_b[row], gb)
    np.testing.assert_array_equal(batch_a[2], 0.0)


def test_the_operator_object_gives_the_command_lines_values():
    ref = reference("kernel_neural_n40.json")
    op = backstep.NeuralOperator(n=40)
    alpha, beta = op.gains([1, -2, 0.5, 3])
    np.testing.assert_array_equal(alpha, ref["alpha_row"])
    np.testing.assert_array_equal(beta, ref["beta_row"])
    a, b = op.kernels([1, -2, 0.5, 3])
    np.testing.assert_array_equal(a[-1], alpha)
    assert np.nanmax(np.abs(a)) == ref["alpha_max_abs"]
    batch_a, _ = op.gains_batch(np.array([[1, -2, 0.5, 3], [0.4, 0.6, 1.0, 0.8]]))
    np.testing.assert_array_equal(batch_a[0], alpha)
    assert op.info["dataset"]["samples"] == 2000
    # The operator approximates the solver: a few percent at the paper's m.
    num = backstep.kernels(m=[0.4, 0.6, 1.0, 0.8], n=40)["alpha_row"]
    a_hat, _ = op.gains([0.4, 0.6, 1.0, 0.8])
    assert np.linalg.norm(a_hat - num) / np.linalg.norm(num) < 0.05
