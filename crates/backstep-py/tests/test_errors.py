"""Bad input: a Python exception with the command line's one-line message, never a crash."""

import numpy as np
import pytest

import backstep

# (Python call, exception, the matching command line, a part of the message both print).
CASES = [
    (lambda: backstep.kernels(mu=0), ValueError, ["kernel", "--mu", "0"],
     "invalid parameter mu = 0: must be finite and > 0"),
    (lambda: backstep.kernels(q=float("-inf")), ValueError, ["kernel", "--q", "-inf"], "q = -inf"),
    (lambda: backstep.kernels(m=[float("nan"), 1, 1, 1]), ValueError,
     ["kernel", "--m", "nan,1,1,1"], "m1 = NaN"),
    (lambda: backstep.kernels(n=1), ValueError, ["kernel", "--n", "1"],
     "invalid grid size n = 1: need at least 2 intervals"),
    (lambda: backstep.kernels(n=1000000), ValueError, ["kernel", "--n", "1000000"], "N ≤ 100000"),
    (lambda: backstep.kernels(n=50000, full=True), ValueError,
     ["kernel", "--n", "50000", "--full"], "would need 20.0 GB"),
    (lambda: backstep.kernels(m=[1e6, 0, 1e6, 0]), ValueError,
     ["kernel", "--m", "1e6,0,1e6,0"], "grid too coarse"),
    (lambda: backstep.kernels(q=1e300), ValueError, ["kernel", "--q", "1e300"], "no grid"),
    (lambda: backstep.kernels(source="neural", lam=2), ValueError,
     ["kernel", "--source", "neural", "--lambda", "2"],
     "model mismatch: trained for lambda = 1, asked for 2"),
    (lambda: backstep.kernels(source="neural", model="/nonexistent"), FileNotFoundError,
     ["kernel", "--source", "neural", "--model", "/nonexistent"], "model not found"),
    (lambda: backstep.simulate(dt=0), ValueError, ["simulate", "--dt", "0"], "dt = 0"),
    (lambda: backstep.simulate(t_final=float("nan")), ValueError,
     ["simulate", "--t-final", "nan"], "t_final = NaN"),
    (lambda: backstep.simulate(t_final=1e30), ValueError, ["simulate", "--t-final", "1e30"],
     "the limit is max_steps = 10000000"),
    (lambda: backstep.simulate(n=100000000), ValueError, ["simulate", "--n", "100000000"],
     "N ≤ 100000"),
    (lambda: backstep.simulate(n=50000), ValueError, ["simulate", "--n", "50000"],
     "kernel grid-point updates"),
    (lambda: backstep.simulate(scheme="upwind", dt=0.05), ValueError,
     ["simulate", "--scheme", "upwind", "--dt", "0.05"], "unstable time step: CFL number"),
    (lambda: backstep.simulate("adaptive-neural", model="/nonexistent"), FileNotFoundError,
     ["simulate", "--controller", "adaptive-neural", "--model", "/nonexistent"],
     "cannot use the model in /nonexistent: model not found"),
    (lambda: backstep.simulate(config="/nonexistent.toml"), OSError,
     ["simulate", "--config", "/nonexistent.toml"], "cannot read config /nonexistent.toml"),
]


def message(call, kind):
    with pytest.raises(kind) as info:
        call()
    text = str(info.value)
    assert "\n" not in text
    return text


@pytest.mark.parametrize("call, kind, argv, needle", CASES)
def test_bad_input_raises_the_command_lines_message(call, kind, argv, needle, cli, tmp_path):
    text = message(call, kind)
    assert needle in text
    status, stderr = cli(*argv, "--out", str(tmp_path)) if argv[0] == "simulate" else cli(*argv)
    assert status == 1 and stderr == f"error: {text}"


def test_a_malformed_config_names_the_line_as_the_command_line_does(cli, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[sim]\nt_finl = 3.0\n")
    text = message(lambda: backstep.simulate(config=path), ValueError)
    assert text.startswith(f"malformed config {path}:2:1: unknown field `t_finl`")
    assert cli("simulate", "--config", str(path), "--out", str(tmp_path)) == (1, f"error: {text}")
    bad_dict = message(lambda: backstep.simulate(config={"sim": {"dt": "fast"}}), ValueError)
    assert bad_dict.startswith("malformed config dict: sim.dt: invalid type: string \"fast\"")


@pytest.mark.parametrize(
    "call, needle",
    [
        (lambda: backstep.kernels(m=[1, 2, 3]), "m needs exactly four values m1,m2,m3,m4, got 3"),
        (lambda: backstep.kernels(model="x"), "model is only read with source=\"neural\""),
        (lambda: backstep.kernels(source="spectral"), "unknown kernel source \"spectral\""),
        (lambda: backstep.simulate("bogus"), "unknown controller \"bogus\": use one of adaptive"),
        (lambda: backstep.simulate("exact", model="x"), "model is only read by controller"),
        (lambda: backstep.simulate(scheme="spectral"), "spectral"),
        (lambda: backstep.simulate(m=[1, 1, 1]), "m needs exactly four values"),
        (lambda: backstep.KernelSolver(1), "invalid grid size n = 1"),
        (lambda: backstep.KernelSolver(10).gains([1, 2]), "m needs exactly four values"),
        (lambda: backstep.KernelSolver(10).gains_batch(np.zeros((3, 5))), "m needs 4 columns"),
        (lambda: backstep.KernelSolver(10).gains_batch(np.array([[0, 0, 0, np.inf]])),
         "row 0, m = [0.0, 0.0, 0.0, inf]: invalid parameter m4 = inf"),
        (lambda: backstep.NeuralOperator(n=10).gains([np.nan, 0, 0, 0]),
         "non-finite parameter m_hat[0] = NaN"),
        (lambda: backstep.Plant(mu=-1), "invalid parameter mu = -1"),
        (lambda: backstep.Plant(dt=-0.1), "invalid parameter dt = -0.1"),
        (lambda: backstep.Plant(n=10).reset(np.zeros(11), np.zeros(10)), "length mismatch"),
        (lambda: backstep.Plant(n=10).reset(np.zeros(11), np.full(11, np.nan)), "finite"),
        (lambda: backstep.Plant().step(float("nan")), "invalid control U = NaN"),
        (lambda: backstep.backstepping_u(np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(4)),
         "length mismatch"),
    ],
)
def test_python_only_misuse_raises_value_error(call, needle):
    assert needle in message(call, ValueError)


def test_wrong_types_raise_type_error():
    with pytest.raises(TypeError):
        backstep.kernels(n="fifty")
    with pytest.raises(TypeError):
        backstep.simulate(bogus=1)


# Words of the binding layer that no message may hold.
INTERNAL = ("C long", "usize", "PyString", "PyBool", "PyArray", "cannot be converted", "line 1 column")


@pytest.mark.parametrize(
    "call, kind, needle",
    [
        (lambda: backstep.kernels(n=2**64), ValueError, "n must be an integer from 0 to 2**64 - 1, got 18446744073709551616"),
        (lambda: backstep.kernels(n=-1), ValueError, "n must be an integer ≥ 0, got -1"),
        (lambda: backstep.kernels(n=50.0), TypeError, "n must be an integer ≥ 0, got 50.0 (a float)"),
        (lambda: backstep.kernels(n=True), TypeError, "n must be an integer ≥ 0, got True (a bool)"),
        (lambda: backstep.kernels(lam="1"), TypeError, "lam must be a number, got '1' (a str)"),
        (lambda: backstep.kernels(full=1), TypeError, "full must be True or False, got 1 (an int)"),
        (lambda: backstep.kernels(source=None), TypeError, "source must be a string, got None (a NoneType)"),
        (lambda: backstep.observer_gains(sensor=3), TypeError, "sensor must be a string, got 3 (an int)"),
        (lambda: backstep.canonical_form(q=[1]), TypeError, "q must be a number, got [1] (a list)"),
        (lambda: backstep.simulate(seed=-1), ValueError, "seed must be an integer with 0 ≤ seed < 2**64, got -1"),
        (lambda: backstep.simulate(seed=2**70), ValueError, "got 1180591620717411303424"),
        (lambda: backstep.simulate("adaptive-output-feedback", estimator=1), TypeError, "estimator must be a string, got 1 (an int)"),
        (lambda: backstep.simulate(controller=7), TypeError, "controller must be a string, got 7 (an int)"),
        (lambda: backstep.simulate(snapshots=-3), ValueError, "snapshots must be an integer ≥ 0, got -3"),
        (lambda: backstep.simulate(guard="yes"), TypeError, "guard must be True or False, got 'yes' (a str)"),
        (lambda: backstep.simulate(t_final="2"), TypeError, "t_final must be a number, got '2' (a str)"),
        (lambda: backstep.dataset(samples=10, shard=(3, 3)), ValueError, "shard: invalid configuration shard = 3/3"),
        (lambda: backstep.dataset(samples=10, shard=[3, 3]), TypeError, 'shard must be "I/N" or a pair (I, N) of integers'),
        (lambda: backstep.dataset(samples=-1), ValueError, "samples must be an integer ≥ 0, got -1"),
        (lambda: backstep.dataset(m_bar="4"), TypeError, "m_bar must be a number, got '4' (a str)"),
        (lambda: backstep.table(dx="0.1"), TypeError, "dx must be a list of numbers, got '0.1' (a str)"),
        (lambda: backstep.KernelSolver(n=5.5), TypeError, "n must be an integer ≥ 0, got 5.5 (a float)"),
        (lambda: backstep.KernelSolver(lam="x"), TypeError, "lam must be a number, got 'x' (a str)"),
        (lambda: backstep.NeuralOperator(n=-1), ValueError, "n must be an integer ≥ 0, got -1"),
        (lambda: backstep.Plant(dt="0.1"), TypeError, "dt must be a number, got '0.1' (a str)"),
        (lambda: backstep.Plant(n=10).step("1"), TypeError, "u must be a number, got '1' (a str)"),
        (lambda: backstep.NonlinearEpisode(seed=-1), ValueError, "seed must be an integer with 0 ≤ seed < 2**64, got -1"),
        (lambda: backstep.NonlinearEpisode(amplitude="big"), TypeError, "amplitude must be a number, got 'big' (a str)"),
        (lambda: backstep.kernels(source="neural", model=1), TypeError, "model must be a path (a str or an os.PathLike), got 1 (an int)"),
        (lambda: backstep.simulate("adaptive-neural", model=2.0), TypeError, "model must be a path"),
        (lambda: backstep.merge_datasets("a.safetensors"), TypeError, "files must be a list of paths (str or os.PathLike), got 'a.safetensors' (a str)"),
        (lambda: backstep.merge_datasets([1]), TypeError, "files must be a list of paths"),
        (lambda: backstep.dataset(samples=4, n=4, out=3), TypeError, "out must be a path"),
        (lambda: backstep.Plant(n=4).reset("0", np.zeros(5)), TypeError, "psi must be a 1-D array of numbers, got '0' (a str)"),
        (lambda: backstep.Plant(n=4).reset(np.zeros(5), np.zeros((5, 2))), TypeError, "phi must be a 1-D array of numbers, got an array of shape [5, 2]"),
        (lambda: backstep.backstepping_u(["a"], np.zeros(3), np.zeros(3), np.zeros(3)), TypeError, "alpha must be a 1-D array of numbers"),
        (lambda: backstep.simulate(config=3), ValueError, "config must be a path or a dict, not 3 (an int)"),
    ],
)
def test_every_argument_is_named_with_what_it_must_be_and_what_was_given(call, kind, needle):
    text = message(call, kind)
    assert needle in text
    assert not any(word in text for word in INTERNAL), text


def test_numpy_integers_and_floats_are_numbers_and_lists_are_arrays():
    r = backstep.simulate("exact", n=np.int64(20), t_final=np.float32(0.5), snapshots=np.int32(0))
    assert r["n"] == 20 and r["t_final"] == 0.5
    plant = backstep.Plant(n=4)
    plant.reset([1, 2, 3, 4, 5], np.arange(5, dtype=np.float32))
    np.testing.assert_array_equal(plant.phi, np.arange(5.0))


def config_file(tmp_path, text):
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "table, toml",
    [
        ({"sim": {"t_final": float("nan")}}, "[sim]\nt_final = nan\n"),
        ({"sim": {"dt": float("inf")}}, "[sim]\ndt = inf\n"),
        ({"sim": {"plant": {"lambda": 1.0, "mu": 1.0, "q": 1.0, "m": [0.4, float("-inf"), 1.0, 0.8]}}},
         "[sim.plant]\nlambda = 1.0\nmu = 1.0\nq = 1.0\nm = [0.4, -inf, 1.0, 0.8]\n"),
        ({"adaptive": {"rho": [float("nan")] * 4}}, "[adaptive]\nrho = [nan, nan, nan, nan]\n"),
    ],
)
def test_nan_and_inf_in_a_config_dict_read_as_in_toml(table, toml, tmp_path):
    from_dict = message(lambda: backstep.simulate(config=table), ValueError)
    from_file = message(lambda: backstep.simulate(config=config_file(tmp_path, toml)), ValueError)
    assert from_dict == from_file
    assert "malformed" not in from_dict and "NaN" in from_dict or "inf" in from_dict


@pytest.mark.parametrize(
    "config, needle",
    [
        ({"sim": {"dt": "fast"}}, 'malformed config dict: sim.dt: invalid type: string "fast", expected a number'),
        ({"sim": {"n": -1}}, "malformed config dict: sim.n: invalid value: integer `-1`, expected an integer ≥ 0"),
        ({"sim": {"n": 2**70}}, "malformed config dict: sim.n = 1180591620717411303424 (an int) is out of the range of integers"),
        ({"sim": {"dt": None}}, "malformed config dict: sim.dt = None: leave the key out for its default"),
        ({"sim": {"t_finl": 1.0}}, "malformed config dict: sim.t_finl: unknown field `t_finl`"),
        ({"model": {"kind": "arz", "cells": -1}}, "malformed config dict: model.cells: invalid value: integer `-1`"),
        ({"model": {"kind": "tidal"}}, "malformed config dict: model.kind: unknown variant `tidal`"),
        ({"sim": {"plant": {"m": [1, object(), 1, 1]}}}, "malformed config dict: sim.plant.m[1] must be a number, a string"),
        ({"system": {"mu": [1.0]}}, "malformed config dict: system: missing field `lambda`"),
        ({1: {}}, "malformed config dict: keys must be strings, got 1 (an int) in the top level"),
    ],
)
def test_a_bad_config_dict_names_its_key_not_an_internal_column(config, needle):
    text = message(lambda: backstep.simulate(config=config), ValueError)
    assert text.startswith(needle), text
    assert not any(word in text for word in INTERNAL), text


def test_a_dry_run_makes_the_checks_and_runs_nothing():
    assert backstep.simulate(dry_run=True) is None
    assert backstep.simulate("exact", config={"system": {"lambda": [1.0], "mu": [1.0]}}, dry_run=True) is None
    assert message(lambda: backstep.simulate(n=1, dry_run=True), ValueError) == message(lambda: backstep.simulate(n=1), ValueError)
    assert backstep.dataset(samples=10, n=8, shard="1/2", dry_run=True) is None
    assert "samples at N = 50 need" in message(lambda: backstep.dataset(samples=10**9, dry_run=True), ValueError)
