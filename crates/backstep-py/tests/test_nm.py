"""n + m systems: a config with a [system] table through kernels() and simulate(): the 2x2
plant written as a system, the command line's JSON and summary, finite-time convergence of
the exact feedback, and the errors of a bad config or a 2x2 keyword."""

import json
import os
import subprocess

import numpy as np
import pytest

import backstep
from conftest import ROOT

EXPERIMENTS = ROOT / "experiments"
PAPER = EXPERIMENTS / "nm-paper.toml"
TWO_PLUS_TWO = EXPERIMENTS / "nm-2plus2.toml"
ONE_PLUS_THREE = EXPERIMENTS / "nm-1plus3.toml"
TIMINGS = {"solve_seconds", "kernel_seconds", "run_seconds"}

# experiments/nm-2plus2.toml as a mapping.
SYSTEM = {
    "lambda": [1.0, 2.0],
    "mu": [1.5, 0.7],
    "sigma_pp": [[0.2, -0.3], [0.4, 0.1]],
    "sigma_pm": [[0.5, 0.2], [-0.3, 0.6]],
    "sigma_mp": [[0.7, -0.4], [0.3, 0.9]],
    "sigma_mm": [[0.3, 0.8], [-0.6, -0.2]],
    "q0": [[0.5, 0.1], [0.2, 1.0]],
}


def command_line():
    """The `backstep` binary of $BACKSTEP_BIN (scripts/test sets it); skips when unset."""
    binary = os.environ.get("BACKSTEP_BIN")
    if not binary:
        pytest.skip("BACKSTEP_BIN is not set (scripts/test sets it to the built command line)")
    return binary


def lower(rows):
    """Rows of a triangle (row k has k+1 entries) as (N+1, N+1) with NaN above the diagonal."""
    n = len(rows) - 1
    a = np.full((n + 1, n + 1), np.nan)
    for k, r in enumerate(rows):
        a[k, : k + 1] = r
    return a


def test_the_paper_plant_as_a_system_gives_the_2x2_gains():
    nm = backstep.kernels(config=PAPER, n=100)
    two = backstep.kernels(n=100)
    assert (nm["n"], nm["states_right"], nm["states_left"]) == (100, 1, 1)
    assert nm["k_row"].shape == (1, 1, 101) and nm["l_row"].shape == (1, 1, 101)
    assert nm["k_row"].dtype == np.float64
    np.testing.assert_array_equal(nm["xi"], two["xi"])
    np.testing.assert_allclose(nm["k_row"][0, 0], two["alpha_row"], rtol=0, atol=2e-6)
    np.testing.assert_allclose(nm["l_row"][0, 0], two["beta_row"], rtol=0, atol=2e-6)
    assert "k" not in nm and nm["solve_seconds"] >= 0


def test_a_path_a_string_and_a_dict_with_numpy_values_are_the_same_system():
    from_path = backstep.kernels(config=TWO_PLUS_TWO, n=16)
    from_str = backstep.kernels(config=str(TWO_PLUS_TWO), n=16)
    arrays = {k: np.array(v) for k, v in SYSTEM.items()}
    from_dict = backstep.kernels(config={"system": arrays}, n=16)
    for r in (from_str, from_dict):
        for key in ("xi", "k_row", "l_row"):
            np.testing.assert_array_equal(r[key], from_path[key], err_msg=key)


def test_the_full_kernels_end_in_the_gains_and_are_nan_above_the_diagonal():
    r = backstep.kernels(config=ONE_PLUS_THREE, n=24, full=True)
    assert (r["states_right"], r["states_left"]) == (1, 3)
    assert r["k"].shape == (3, 1, 25, 25) and r["l"].shape == (3, 3, 25, 25)
    np.testing.assert_array_equal(r["k"][:, :, -1, :], r["k_row"])
    np.testing.assert_array_equal(r["l"][:, :, -1, :], r["l_row"])
    above = np.triu(np.ones((25, 25), dtype=bool), k=1)
    assert np.all(np.isnan(r["k"][..., above])) and np.all(np.isnan(r["l"][..., above]))
    assert np.all(np.isfinite(r["k"][..., ~above])) and np.all(np.isfinite(r["l"][..., ~above]))


def test_kernels_equal_the_command_lines_json():
    binary = command_line()
    out = subprocess.run(
        [binary, "kernel", "--config", str(TWO_PLUS_TWO), "--n", "32", "--full"],
        capture_output=True, text=True, check=True,
    )
    ref = json.loads(out.stdout)
    r = backstep.kernels(config=TWO_PLUS_TWO, n=32, full=True)
    assert set(r) == set(ref)
    for key, want in ref.items():
        if key in TIMINGS:
            continue
        if key in ("k", "l"):
            got = r[key]
            for i, row in enumerate(want):
                for c, tri in enumerate(row):
                    np.testing.assert_array_equal(got[i, c], lower(tri), err_msg=f"{key}[{i}][{c}]")
        elif isinstance(want, list):
            assert r[key].shape == np.shape(want), key
            np.testing.assert_array_equal(r[key], want, err_msg=key)
        else:
            assert r[key] == want, key


@pytest.mark.parametrize("controller", ["exact", "minimum-time", "output-feedback", "open-loop"])
def test_runs_equal_the_command_lines_summary(tmp_path, controller):
    binary = command_line()
    subprocess.run(
        [binary, "simulate", "--controller", controller, "--config", str(TWO_PLUS_TWO),
         "--n", "32", "--t-final", "2", "--out", str(tmp_path)],
        capture_output=True, text=True, check=True,
    )
    ref = json.loads((tmp_path / "summary.json").read_text())
    r = backstep.simulate(controller, config=TWO_PLUS_TWO, n=32, t_final=2)
    assert set(ref) <= set(r)
    for key, want in ref.items():
        if key in TIMINGS:
            continue
        if isinstance(want, list):
            assert r[key].shape == np.shape(want), key
            np.testing.assert_array_equal(r[key], want, err_msg=key)
        else:
            assert r[key] == want, key


def test_the_exact_feedback_of_2plus2_reaches_zero_after_t_f():
    r = backstep.simulate("exact", config=TWO_PLUS_TWO)
    assert r["controller"] == "exact" and (r["states_right"], r["states_left"]) == (2, 2)
    s = r["steps"] + 1
    assert r["t"].shape == (s,) and r["norm"].shape == (s,) and r["U"].shape == (s, 2)
    assert r["norm"][-1] / r["norm"][0] < 1e-5, r["norm"][-1] / r["norm"][0]
    t_f = 1 / 1.0 + 1 / 1.5 + 1 / 0.7
    assert r["t_F"] == pytest.approx(t_f)
    assert r["convergence_time"] is not None and r["convergence_time"] <= 1.05 * t_f
    assert r["t"][-1] == pytest.approx(np.ceil(150 * t_f) / 100)
    # The states every steps/200 steps and the last, on the run's grid.
    k = r["snapshot_t"].shape[0]
    assert r["snapshot_t"][0] == 0 and r["snapshot_t"][-1] == r["t"][-1]
    assert r["snapshot_u"].shape == (k, 2, 101) and r["snapshot_v"].shape == (k, 2, 101)
    assert r["x"].shape == (101,)
    open_loop = backstep.simulate("open-loop", config={"system": SYSTEM}, t_final=2, snapshots=0)
    assert open_loop["convergence_time"] is None and open_loop["snapshot_t"].shape == (0,)
    np.testing.assert_array_equal(open_loop["U"], 0.0)


BAD = {**SYSTEM, "sigma_pm": [[0.5], [0.3]]}


@pytest.mark.parametrize(
    "config, message",
    [
        ({"system": BAD}, "sigma_pm must be 2×2 (n×m), got 2×1"),
        ({"system": {**SYSTEM, "q0": [[0.5, 0.1]]}}, "q0 must be 2×2 (n×m), got 1×2"),
        ({"system": {**SYSTEM, "sigma_mm": [0.3, 0.8]}}, "system.sigma_mm"),
        ({"system": {**SYSTEM, "mu": [0.7, 1.5]}}, "mu[2]"),
        ({"system": {**SYSTEM, "sigma": 1}}, "unknown field `sigma`"),
        ({"system": SYSTEM, "sim": {"n": 10}},
         'holds only the "system" and "family" tables, not "sim"'),
        ({"system": [1, 2]}, "system must be a table"),
    ],
)
def test_a_bad_config_dict_names_the_field(config, message):
    with pytest.raises(ValueError) as info:
        backstep.kernels(config=config)
    assert message in str(info.value)
    with pytest.raises(ValueError) as info:
        backstep.simulate("exact", config=config)
    assert message in str(info.value)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda c: backstep.kernels(config=c, lam=2), "lam is not read for an n + m [system]"),
        (lambda c: backstep.kernels(config=c, m=[1, 2, 3, 4]), "got m=[1.0, 2.0, 3.0, 4.0]"),
        (lambda c: backstep.kernels(config=c, source="operator"),
         'source must be "numerical" (the marching solver) or "neural"'),
        (lambda c: backstep.kernels(config=c, n=1), "the kernel grid needs 2 ≤ n ≤ 8192"),
        (lambda c: backstep.kernels(config=c, n=9000, full=True), "n = 9000"),
        (lambda c: backstep.kernels(config=ONE_PLUS_THREE, n=8000, full=True),
         "n = 8000 is too large: K and L of the 1 + 3 system"),
        (lambda c: backstep.simulate(config=c),
         'controller must be one of "exact", "minimum-time", "output-feedback", "open-loop" for an n + m [system], got "adaptive"'),
        (lambda c: backstep.simulate("exact", c, scheme="upwind"), "got scheme='upwind'"),
        (lambda c: backstep.simulate("exact", c, dt=0), "dt = 0"),
        (lambda c: backstep.simulate("exact", c, t_final=1e30), "max_steps"),
        (lambda c: backstep.observer_gains(config=c), "only kernels() and simulate() read"),
        (lambda c: backstep.canonical_form(config=c), "only kernels() and simulate() read"),
    ],
)
def test_2x2_keywords_and_bad_settings_are_refused_by_name(call, message):
    for config in ({"system": SYSTEM}, TWO_PLUS_TWO):
        with pytest.raises(ValueError) as info:
            call(config)
        assert message in str(info.value)
