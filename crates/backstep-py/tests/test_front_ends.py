"""Python does what the command line does, with its numbers: varying-coefficient kernels,
observer gains, family data sets, runs on the sloped channel, numpy arrays throughout.

The references are the command line's own outputs, the golden files of
crates/backstep-cli/tests/golden (written by `backstep kernel` and `backstep simulate`; see
crates/backstep-cli/tests/golden.rs)."""

import json
import warnings

import numpy as np
import pytest

import backstep
from conftest import ROOT

GOLDEN = ROOT / "crates" / "backstep-cli" / "tests" / "golden"
VARYING = ROOT / "experiments" / "varying.toml"
VARYING_MODEL = ROOT / "models" / "deeponet-varying"


def golden(name):
    return json.loads((GOLDEN / f"{name}.json").read_text())


def assert_same(got, want, path=""):
    """Every key of the command line's output, bit for bit (timings excluded)."""
    for key, w in want.items():
        if "seconds" in key or key == "model":
            continue
        assert key in got, f"{path}{key} missing"
        g = got[key]
        if isinstance(w, dict):
            assert_same(g, w, f"{path}{key}.")
        elif isinstance(w, list) and w and isinstance(w[0], (int, float)) and not isinstance(w[0], bool):
            np.testing.assert_array_equal(np.asarray(g, dtype=np.float64), np.asarray(w, dtype=np.float64), err_msg=path + key)
        else:
            assert g == w, f"{path}{key}: {g!r} != {w!r}"


@pytest.mark.parametrize(
    "name, args",
    [
        ("kernel-varying", dict(config=VARYING)),
        ("kernel-varying-neural", dict(config=VARYING, source="neural", model=VARYING_MODEL)),
        ("kernel-paper-full", dict(n=20, full=True)),
    ],
)
def test_kernels_of_a_config_equal_the_command_lines(name, args):
    k = backstep.kernels(**args)
    want = golden(name)
    for key in ("alpha", "beta"):
        if key in want:
            rows = want.pop(key)
            for i, r in enumerate(rows):
                np.testing.assert_array_equal(k[key][i, : i + 1], r)
    assert_same(k, want)


def test_a_plant_mapping_gives_the_files_kernels():
    plant = {
        "lambda": "0.4/(1 - 0.3*x) + sqrt(1 - 0.3*x)",
        "mu": "sqrt(1 - 0.3*x) - 0.4/(1 - 0.3*x)",
        "q": 1.0,
        "m": np.array([0.2, 0.3, 0.5, 0.4]),
        "g": ["1/(1 - 0.3*x)"] * 4,
    }
    assert_same(backstep.kernels(config=plant), golden("kernel-varying"))
    # Keywords override the file, as the flags do.
    k = backstep.kernels(config=VARYING, m=[0.0, 0.0, 0.0, 0.0])
    assert np.all(k["alpha_row"] == 0.0) and np.all(k["beta_row"] == 0.0)


@pytest.mark.parametrize("sensor", ["anti-collocated", "collocated"])
@pytest.mark.parametrize("source", ["numerical", "neural"])
def test_observer_gains_equal_the_command_lines(sensor, source):
    g = backstep.observer_gains(sensor=sensor, source=source)
    suffix = "-neural" if source == "neural" else ""
    assert_same(g, golden(f"kernel-observer-{sensor}{suffix}"))
    assert g["p1"].dtype == np.float64


def test_observer_gains_of_a_varying_plant_and_bad_input():
    assert_same(
        backstep.observer_gains(sensor="collocated", config=VARYING), golden("kernel-observer-varying")
    )
    with pytest.raises(ValueError, match="anti-collocated"):
        backstep.observer_gains(sensor="middle")
    with pytest.raises(ValueError, match="constant coefficients"):
        backstep.observer_gains(config=VARYING, source="neural")
    with pytest.raises(ValueError, match='model is only read with source="neural"'):
        backstep.observer_gains(model="x")


def test_runs_on_the_sloped_channel_equal_the_command_lines():
    for controller in ("adaptive", "exact", "output-feedback"):
        r = backstep.simulate(controller, VARYING)
        assert_same(r, golden(f"varying-{controller}"))
    r = backstep.simulate("adaptive-neural", VARYING, model=VARYING_MODEL)
    assert_same(r, golden("varying-adaptive-neural"))
    assert r["fallback"].dtype.kind == "U" and set(r["fallback"]) == {"none"}
    assert isinstance(r["m_true"], np.ndarray)
    r = backstep.simulate("output-feedback", sensor_noise=0.01, seed=1)
    assert_same(r, golden("paper-output-feedback-noise"))
    r = backstep.simulate("adaptive-output-feedback")
    assert_same(r, golden("paper-adaptive-output-feedback"))


def test_a_config_mapping_may_hold_numpy_values():
    plant = {"lambda": 1.0, "mu": 1.0, "q": 1.0, "m": np.array([0.1, 0.2, 0.3, 0.4])}
    cfg = {"sim": {"n": np.int64(20), "t_final": np.float32(0.5), "plant": plant}}
    r = backstep.simulate("exact", cfg)
    assert r["n"] == 20 and r["steps"] == 100
    np.testing.assert_array_equal(r["m_true"], [0.1, 0.2, 0.3, 0.4])
    with pytest.raises(ValueError, match="config must be a path or a dict"):
        backstep.simulate("exact", 42)


def test_a_family_data_set_equals_the_command_lines_file(tmp_path, cli):
    out = tmp_path / "py.safetensors"
    d = backstep.dataset(samples=6, n=10, seed=3, m_bar=2.0, config=VARYING, out=out)
    assert d["m"].shape == (6, 4) and np.all(np.abs(d["m"]) <= 2.0)
    assert d["config"]["family"] is not None
    ref = tmp_path / "cli.safetensors"
    status, err = cli(
        "dataset", "--samples", "6", "--n", "10", "--seed", "3", "--m-bar", "2",
        "--config", str(VARYING), "--out", str(ref),
    )
    assert status == 0, err
    assert out.read_bytes() == ref.read_bytes()


def test_the_plant_steps_a_varying_plant_as_the_closed_loop_does():
    x = np.linspace(0.0, 1.0, 51)
    plant = backstep.Plant(config=VARYING)
    plant.reset(np.ones(51), 2.0 * np.sin(10.0 * x) + 3.0)
    r = backstep.simulate("open-loop", VARYING, t_final=0.1)
    norms = [plant.psi_norm + plant.phi_norm]
    for _ in range(20):
        plant.step(0.0)
        norms.append(plant.psi_norm + plant.phi_norm)
    np.testing.assert_allclose(norms[1:], r["norm"][1:], rtol=1e-12)
    assert 'Plant(lam="0.4/(1 - 0.3*x)' in repr(plant)


def test_the_operator_refuses_couplings_outside_its_box():
    op = backstep.NeuralOperator(n=20)
    with pytest.raises(ValueError, match="outside the box"):
        op.gains([100.0] * 4)
    with pytest.raises(ValueError, match="outside the box"):
        op.gains_batch(np.array([[0.0] * 4, [5.0] * 4]))
    with pytest.raises(ValueError, match="allow_extrapolation"):
        backstep.kernels(m=[6, 6, 6, 6], source="neural")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        k = backstep.kernels(m=[6, 6, 6, 6], source="neural", allow_extrapolation=True)
        assert any("numerical solver answered" in str(x.message) for x in w)
    assert k["fallback"] == "domain"
    np.testing.assert_array_equal(k["alpha_row"], backstep.kernels(m=[6, 6, 6, 6])["alpha_row"])
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        backstep.NeuralOperator(n=20, allow_extrapolation=True).gains([5.0] * 4)
        assert any("extrapolates" in str(x.message) for x in w)


def test_docstrings_are_visible_to_help():
    for f in (backstep.kernels, backstep.observer_gains, backstep.simulate, backstep.dataset):
        assert f.__doc__ and len(f.__doc__) > 80, f.__name__


def test_arguments_take_what_numpy_users_pass_and_bad_ones_are_named():
    ref = backstep.kernels(m=[0.4, 0.6, 1.0, 0.8])["alpha_row"]
    for m in ((0.4, 0.6, 1.0, 0.8), np.array([0.4, 0.6, 1.0, 0.8]), [np.float64(0.4), 0.6, 1, 0.8]):
        np.testing.assert_array_equal(backstep.kernels(m=m)["alpha_row"], ref)
    solver = backstep.KernelSolver(20)
    a64, _ = solver.gains_batch(np.array([[0.4, 0.6, 1.0, 0.8]] * 2))
    a32, _ = solver.gains_batch(np.array([[0.5, 0.5, 1.0, 0.75]] * 2, dtype=np.float32))
    alist, _ = solver.gains_batch([[0.5, 0.5, 1.0, 0.75]])
    np.testing.assert_array_equal(a32[0], alist[0])
    assert a64.shape == (2, 21)
    for call, needle in [
        (lambda: backstep.kernels(m="1,2,3,4"), "m must be numbers (a list or a numpy array), not the string '1,2,3,4'"),
        (lambda: backstep.kernels(m=[[1, 2], [3, 4]]), "m must be four numbers m1,m2,m3,m4 (a list or a 1-D array), got an array of shape [2, 2]"),
        (lambda: solver.gains_batch(np.zeros((3, 5))), "m needs 4 columns m1,m2,m3,m4 (an (S, 4) array), got shape [3, 5]"),
        (lambda: backstep.kernels(m=["a", "b", "c", "d"]), "m must be real numbers"),
        (lambda: backstep.simulate(m=np.array([1, 2, 3])), "m needs exactly four values m1,m2,m3,m4, got 3"),
    ]:
        with pytest.raises(ValueError) as e:
            call()
        assert needle in str(e.value), str(e.value)
    for call, needle in [
        (lambda: backstep.kernels(n=-5), "n must be an integer ≥ 0, got -5"),
        (lambda: backstep.simulate("output-feedback", seed=-1), "seed must be an integer with 0 ≤ seed < 2**64, got -1"),
        (lambda: backstep.simulate(snapshots=-1), "snapshots must be an integer ≥ 0, got -1"),
        (lambda: backstep.dataset(samples=-3), "samples must be an integer ≥ 0, got -3"),
        (lambda: backstep.dataset(samples=10**9, n=50), "of memory"),
    ]:
        with pytest.raises(ValueError, match=needle.replace("(", r"\(").replace(")", r"\)").replace("*", r"\*")):
            call()


def test_save_every_thins_every_array_alike():
    r = backstep.simulate("adaptive-neural", save_every=300)
    assert r["save_every"] == 300
    for key in ("t", "norm", "u", "psi_norm", "phi_norm", "kernel_seconds", "kernel_error", "guard_discrepancy", "fallback"):
        assert len(r[key]) == 8, key
    assert r["m_hat"].shape == (8, 4) and r["t"][-1] == 10.0
    full = backstep.simulate("adaptive-neural")
    np.testing.assert_array_equal(r["m_hat"][1], full["m_hat"][300])
    with pytest.raises(ValueError, match="save_every must be at least 1"):
        backstep.simulate(save_every=0)


def test_the_canonical_form_equals_the_command_line():
    assert_same(backstep.canonical_form(), golden("kernel-canonical"))
    with pytest.raises(ValueError, match="q ≠ 0"):
        backstep.canonical_form(q=0.0)
    with pytest.raises(ValueError, match="constant coefficients"):
        backstep.canonical_form(config=VARYING)
