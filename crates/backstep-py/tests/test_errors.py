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
    assert bad_dict.startswith("malformed config dict: invalid type: string \"fast\"")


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
