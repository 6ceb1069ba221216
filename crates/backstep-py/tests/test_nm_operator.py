"""The n + m gain operator from Python: kernels(source="neural") and simulate(gains="neural")
on a config with [system] and [family] (experiments/nm-family.toml and the bundled
models/nm-deeponet), against the solver's gains, the command line's output, and the one-line
errors of a member outside the box, another system and a wrong model folder."""

import json
import shutil
import subprocess

import numpy as np
import pytest

import backstep
from conftest import ROOT, cli_binary

FAMILY = ROOT / "experiments" / "nm-family.toml"
MODEL = ROOT / "models" / "nm-deeponet"
ACCURACY = json.loads((MODEL / "accuracy.json").read_text())

# experiments/nm-family.toml as a mapping.
SYSTEM = {
    "lambda": [1.0, 2.0],
    "mu": [1.5, 0.7],
    "sigma_pp": [[0.2, -0.3], [0.4, 0.1]],
    "sigma_pm": [[0.5, 0.2], [-0.3, 0.6]],
    "sigma_mp": [[0.7, -0.4], [0.3, 0.9]],
    "sigma_mm": [[0.3, 0.8], [-0.6, -0.2]],
    "q0": [[0.5, 0.1], [0.2, 1.0]],
}
P = 16  # nonzero couplings: one multiplier each


def p95_at(n):
    """The recorded p95 of the operator's gains error at grid n (the nearest grid recorded)."""
    g = min(ACCURACY["grids"], key=lambda g: abs(g["n"] - n))
    return g["p95"]


def relative_l2(a, b):
    """‖a − b‖ / ‖b‖ over every row of K and L stacked."""
    a = np.concatenate([a["k_row"].ravel(), a["l_row"].ravel()])
    b = np.concatenate([b["k_row"].ravel(), b["l_row"].ravel()])
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def member(theta):
    return {"system": SYSTEM, "family": {"low": 0.0, "high": 2.0, "theta": list(theta)}}


@pytest.mark.parametrize("n", [64, 256])
def test_the_operators_gains_are_the_solvers_within_its_recorded_p95(n):
    neural = backstep.kernels(config=FAMILY, source="neural", n=n)
    numerical = backstep.kernels(config=FAMILY, n=n)
    assert neural["source"] == "neural" and "nm-deeponet" in neural["model"]
    np.testing.assert_array_equal(neural["theta"], np.ones(P))
    for key in ("design", "n", "states_right", "states_left"):
        assert neural[key] == numerical[key]
    np.testing.assert_array_equal(neural["xi"], numerical["xi"])
    assert neural["k_row"].shape == numerical["k_row"].shape == (2, 2, n + 1)
    assert neural["l_row"].shape == numerical["l_row"].shape == (2, 2, n + 1)
    error = relative_l2(neural, numerical)
    assert np.isfinite(error) and error < p95_at(n), error


def test_seeded_members_of_the_box_as_dicts_stay_within_the_recorded_p95():
    rng = np.random.default_rng(7)
    errors = []
    for _ in range(5):
        config = member(rng.uniform(0.2, 1.8, P))
        neural = backstep.kernels(config=config, source="neural", n=64)
        numerical = backstep.kernels(config=config, n=64)
        np.testing.assert_array_equal(neural["theta"], config["family"]["theta"])
        errors.append(relative_l2(neural, numerical))
    # p95 over fresh members: the median of five draws stays below it.
    assert np.median(errors) < p95_at(64), errors


def test_an_explicit_model_folder_is_the_bundled_one():
    default = backstep.kernels(config=FAMILY, source="neural", n=64)
    named = backstep.kernels(config=FAMILY, source="neural", model=MODEL, n=64)
    assert named["model"] == str(MODEL)
    np.testing.assert_allclose(named["k_row"], default["k_row"], rtol=0, atol=1e-12)


def test_kernels_equal_the_command_lines_json():
    binary = cli_binary()
    if binary is None:
        pytest.skip("the backstep binary is not built")
    out = subprocess.run(
        [binary, "kernel", "--config", str(FAMILY), "--source", "neural", "--n", "64",
         "--model", str(MODEL)],
        capture_output=True, text=True, check=True,
    )
    cli = json.loads(out.stdout)
    py = backstep.kernels(config=FAMILY, source="neural", model=MODEL, n=64)
    assert set(cli) == set(py)
    for key in ("design", "source", "model", "n", "states_right", "states_left"):
        assert cli[key] == py[key]
    np.testing.assert_allclose(py["theta"], cli["theta"], rtol=0, atol=0)
    np.testing.assert_allclose(py["k_row"], np.array(cli["k_row"]), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(py["l_row"], np.array(cli["l_row"]), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("guard", [None, False])
def test_the_closed_loop_with_the_operators_gains_converges_as_the_solvers(guard):
    kwargs = {} if guard is None else {"guard": guard}
    neural = backstep.simulate("exact", config=FAMILY, gains="neural", n=64, snapshots=0,
                               **kwargs)
    numerical = backstep.simulate("exact", config=FAMILY, n=64, snapshots=0)
    assert neural["gains"] == "neural" and numerical["gains"] == "numerical"
    assert "guard" not in numerical
    g = neural["guard"]
    assert "nm-deeponet" in g["model"] and g["theta"] == [1.0] * P
    assert g["guarded"] is (guard is None)
    assert ("report" in g) is (guard is None)
    if guard is None:
        r = g["report"]
        assert r["checks"] == 1 and r["fallbacks"] == 0
        assert 0 <= r["max_discrepancy"] <= r["tolerance"]
    assert 0 < g["gains_error"] < p95_at(64) and g["gains_seconds"] >= 0
    # Finite-time convergence: both reach 1e-3 of the initial norm within the horizon, close
    # to each other and after t_F.
    t_f = numerical["t_F"]
    assert numerical["convergence_time"] is not None and neural["convergence_time"] is not None
    assert abs(neural["convergence_time"] - numerical["convergence_time"]) < 0.1 * t_f
    assert neural["norm"][-1] < 1e-3 * neural["norm"][0]
    assert np.max(np.abs(neural["norm"] - numerical["norm"])) < 0.05 * neural["norm"][0]


def test_the_run_equals_the_command_lines_summary(tmp_path):
    binary = cli_binary()
    if binary is None:
        pytest.skip("the backstep binary is not built")
    subprocess.run(
        [binary, "simulate", "--controller", "exact", "--config", str(FAMILY), "--gains",
         "neural", "--n", "64", "--out", str(tmp_path / "run")],
        capture_output=True, text=True, check=True,
    )
    cli = json.loads((tmp_path / "run" / "summary.json").read_text())
    py = backstep.simulate("exact", config=FAMILY, gains="neural", n=64, snapshots=0)
    assert cli["gains"] == py["gains"] == "neural"
    assert set(cli["guard"]) == set(py["guard"])
    assert set(cli["guard"]["report"]) == set(py["guard"]["report"])
    for key in ("model", "theta", "guarded"):
        assert cli["guard"][key] == py["guard"][key]
    assert cli["guard"]["gains_error"] == pytest.approx(py["guard"]["gains_error"], rel=1e-9)
    np.testing.assert_allclose(py["norm"], cli["norm"], rtol=1e-9, atol=1e-14)


def test_another_system_is_refused_in_one_line(tmp_path):
    other = {**SYSTEM, "mu": [1.6, 0.7]}
    with pytest.raises(ValueError) as info:
        backstep.kernels(config={"system": other, "family": {}}, source="neural")
    message = str(info.value)
    assert "was trained for another [system]" in message and "\n" not in message


def test_a_member_outside_the_box_is_refused_in_one_line():
    theta = [1.0] * P
    theta[3] = 2.5
    for call in (
        lambda: backstep.kernels(config={"system": SYSTEM, "family": {"theta": theta, "high": 3.0}},
                                 source="neural"),
        lambda: backstep.simulate("exact", config={"system": SYSTEM,
                                                   "family": {"theta": theta, "high": 3.0}},
                                  gains="neural"),
    ):
        with pytest.raises(ValueError) as info:
            call()
        message = str(info.value)
        assert "lies outside the family's box [0, 2]" in message and "\n" not in message
    # Outside the file's own box: the family refuses it before any operator is read.
    with pytest.raises(ValueError) as info:
        backstep.kernels(config=member(theta), source="neural")
    assert "outside the family's box" in str(info.value)


def test_a_wrong_model_folder_is_refused_in_one_line(tmp_path):
    with pytest.raises(ValueError) as info:
        backstep.kernels(config=FAMILY, source="neural", model=ROOT / "models" / "deeponet")
    message = str(info.value)
    assert message.startswith("loading the operator in ") and "\n" not in message
    with pytest.raises(FileNotFoundError) as info:
        backstep.simulate("exact", config=FAMILY, gains="neural", model=tmp_path / "none")
    assert "\n" not in str(info.value)
    # Another system's config beside these weights: one coupling 0.7 -> 2.5.
    mixed = tmp_path / "mixed"
    shutil.copytree(MODEL, mixed)
    config = json.loads((mixed / "config.json").read_text())
    config["system"]["sigma_mp"][0][0] = 2.5
    (mixed / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError) as info:
        backstep.kernels(config=FAMILY, source="neural", model=mixed)
    assert "off the solver's at the centre of its box" in str(info.value)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: backstep.kernels(config=FAMILY, source="neural", full=True),
         "leave out full=True"),
        (lambda: backstep.kernels(config=FAMILY, model=MODEL),
         'model is read with source="neural"'),
        (lambda: backstep.simulate("exact", config=FAMILY, model=MODEL),
         'model is read with gains="neural"'),
        (lambda: backstep.simulate("exact", config=FAMILY, guard=False),
         'guard is read with gains="neural"'),
        (lambda: backstep.simulate("exact", config=FAMILY, gains="solver"),
         'gains must be "numerical"'),
        (lambda: backstep.simulate("open-loop", config=FAMILY, gains="neural"),
         'gains="neural" is read by the exact and minimum-time controllers'),
        (lambda: backstep.simulate("exact", config=FAMILY, gains="neural", guard_tolerance=-1),
         "tolerance"),
        (lambda: backstep.simulate("exact", gains="neural"), "for an n + m [system] config"),
        (lambda: backstep.kernels(config={"system": SYSTEM, "family": {"low": 2, "high": 1}}),
         "low < high"),
        (lambda: backstep.kernels(config={"system": SYSTEM, "family": {"width": 1}}),
         "unknown field `width`"),
    ],
)
def test_bad_settings_are_refused_in_one_line(call, message):
    with pytest.raises(ValueError) as info:
        call()
    assert message in str(info.value) and "\n" not in str(info.value)
