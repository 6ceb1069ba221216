"""Closed loop: the command line's summaries exactly, convergence of the paper's run, configs
from a path, a dict or keywords, snapshots, and a diverged run's partial result."""

import numpy as np
import pytest

import backstep
from conftest import ROOT, reference

TIMINGS = {"wall_seconds", "run_seconds", "evaluation_seconds", "kernel_seconds_total"}


@pytest.mark.parametrize(
    "file, controller, overrides",
    [
        ("summary_adaptive_t1.json", "adaptive", dict(t_final=1)),
        ("summary_adaptive_neural_t1.json", "adaptive-neural", dict(t_final=1)),
        ("summary_exact_t2.json", "exact", dict(m=[1, 2, 1.5, -1], n=40, dt=0.01, t_final=2)),
        ("summary_varying_neural_t2.json", "adaptive-neural",
         dict(config=ROOT / "experiments" / "varying.toml",
              model=ROOT / "models" / "deeponet-varying", t_final=2)),
        ("summary_output_feedback_t3.json", "output-feedback",
         dict(sensor="collocated", sensor_noise=0.01, seed=3, t_final=3)),
    ],
)
def test_runs_equal_the_command_lines_summary(file, controller, overrides):
    ref = reference(file)
    r = backstep.simulate(controller, **overrides)
    for key, want in ref.items():
        got = r[key]
        if isinstance(want, list):
            np.testing.assert_array_equal(got, want, err_msg=key)
        else:
            assert got == want, key
    assert TIMINGS - {"evaluation_seconds"} <= set(r)
    assert ("evaluation_seconds" in r) == (controller == "adaptive-neural")


def test_the_paper_run_converges_and_estimates_m3_m4():
    r = backstep.simulate("adaptive")
    assert r["steps"] == 2000 and r["t"].shape == (2001,)
    assert r["norm"][0] > 3 and r["final_norm"] < 1e-6 * r["norm"][0]
    np.testing.assert_array_equal(r["norm"], r["psi_norm"] + r["phi_norm"])
    assert r["m_hat"].shape == (2001, 4)
    np.testing.assert_array_equal(r["m_hat"][-1], r["m_hat_final"])
    # m3 and m4 are identified to 1e-3; m1, m2 need not be (the state decays first).
    assert np.all(np.abs(r["m_hat_final"][2:] - [1.0, 0.8]) < 1e-3), r["m_hat_final"]
    assert r["kernel_seconds"].shape == (2001,) and r["kernel_seconds_total"] > 0
    open_loop = backstep.simulate("open-loop")
    assert open_loop["final_norm"] > 1e3 * open_loop["norm"][0]
    assert "m_hat" not in open_loop and open_loop["gain_source"] == "none"


def test_config_from_a_path_a_dict_or_keywords_is_the_same_run(tmp_path):
    path = tmp_path / "exp.toml"
    path.write_text("[sim]\nn = 30\nt_final = 0.5\n[sim.plant]\nlambda = 1.0\nmu = 1.0\nq = 1.0\n"
                    "m = [1.0, 0.5, 2.0, -1.0]\n[adaptive]\nrho = [20.0, 20.0, 20.0, 20.0]\n")
    from_path = backstep.simulate("adaptive", path)
    from_str = backstep.simulate("adaptive", str(path))
    plant = {"lambda": 1.0, "mu": 1.0, "q": 1.0, "m": [1.0, 0.5, 2.0, -1.0]}
    as_dict = {"sim": {"n": 30, "t_final": 0.5, "plant": plant},
               "adaptive": {"rho": [20.0] * 4}}
    from_dict = backstep.simulate("adaptive", as_dict)
    over = backstep.simulate("adaptive", {"adaptive": {"rho": [20.0] * 4}}, n=30, t_final=0.5,
                             m=[1.0, 0.5, 2.0, -1.0])
    for r in (from_str, from_dict, over):
        np.testing.assert_array_equal(r["u"], from_path["u"])
        assert r["config"] == from_path["config"]
    assert from_path["config"]["adaptive"]["rho"] == [20.0] * 4
    paper = backstep.simulate("adaptive", ROOT / "experiments" / "paper.toml", t_final=0.5)
    np.testing.assert_array_equal(paper["u"], backstep.simulate("adaptive", t_final=0.5)["u"])


def test_snapshots_hold_the_state_on_the_grid():
    r = backstep.simulate("exact", t_final=1, snapshots=10)
    assert r["psi"].shape == (11, 51) and r["phi"].shape == (11, 51)
    np.testing.assert_allclose(r["snapshot_t"], np.linspace(0, 1, 11), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(r["x"], np.arange(51) / 50)
    np.testing.assert_array_equal(r["psi"][0], 1.0)
    np.testing.assert_allclose(r["phi"][0][:-1], 2 * np.sin(10 * r["x"][:-1]) + 3, rtol=1e-15)
    # The recorded norms are the trapezoidal L2 norms of the snapshots.
    h = 1 / 50
    w = np.full(51, h)
    w[[0, -1]] = h / 2
    for k, t_index in ((0, 0), (10, -1)):
        assert np.sqrt(w @ r["psi"][k] ** 2) == pytest.approx(r["psi_norm"][t_index], rel=1e-13)
        assert np.sqrt(w @ r["phi"][k] ** 2) == pytest.approx(r["phi_norm"][t_index], rel=1e-13)
    assert backstep.simulate("open-loop", t_final=0.1, snapshots=0)["psi"].shape == (0, 51)


def test_a_diverged_run_raises_with_its_partial_result():
    with pytest.raises(backstep.DivergedError) as info:
        backstep.simulate("open-loop", m=[3, 3, 3, 3], t_final=30)
    message, partial = info.value.args
    assert isinstance(info.value, RuntimeError)
    assert message.startswith("open-loop run failed: simulation diverged at t = 2.97")
    assert partial["diverged"]["time"] == pytest.approx(2.97)
    # The trajectory ends at the last sample within the bound, t = 2.965.
    assert len(partial["t"]) == 594 and partial["t"][-1] == pytest.approx(2.965)
    assert partial["norm"][-1] < 1e8


def test_a_true_m_outside_the_adaptive_bound_is_warned_about():
    with pytest.warns(UserWarning, match=r"the true m = \[5.0, 0.0, 0.0, 0.0\] lies outside"):
        backstep.simulate("adaptive", m=[5, 0, 0, 0], t_final=0.1)


def test_output_feedback_reports_the_estimation_error_and_refuses_observer_keys_elsewhere():
    r = backstep.simulate("output-feedback")
    assert r["sensor"] == "anti-collocated"
    assert r["estimation_error"].shape == r["t"].shape
    assert r["estimation_error"][0] > 1 and r["estimation_error"][-1] < 1e-9
    assert r["final_norm"] < 1e-9
    with pytest.raises(ValueError, match="unknown sensor 'middle'"):
        backstep.simulate("output-feedback", sensor="middle")
    with pytest.raises(ValueError, match='sensor_noise is only read by controller="output-feedback"'):
        backstep.simulate("adaptive", sensor_noise=0.1)
    with pytest.raises(ValueError, match="observer.noise = -1"):
        backstep.simulate("output-feedback", sensor_noise=-1.0)


def test_adaptive_output_feedback_reports_the_canonical_estimates():
    r = backstep.simulate("adaptive-output-feedback", t_final=20)
    assert r["controller"] == "adaptive-output-feedback" and r["sensor"] == "anti-collocated"
    assert r["estimator"] == "gradient" and r["gain_source"] == "numerical"
    for key in ("rho_hat", "prediction_error"):
        assert isinstance(r[key], np.ndarray) and r[key].shape == r["t"].shape, key
    for key in ("theta_hat", "kappa_hat", "theta", "kappa"):
        assert isinstance(r[key], np.ndarray) and r[key].shape == r["x"].shape, key
    # theta(0) = (lambda q m3 + m2 m3)/(lambda + mu) = 0.8 and rho = e^{m4/mu} on the paper plant.
    assert abs(r["theta"][0] - 0.8) < 1e-12 and abs(r["rho"] - np.exp(0.8)) < 1e-12
    assert r["rho_hat"][0] == 1.0 and r["final_norm"] < 1e-3
    assert "m_hat" not in r
    ls = backstep.simulate("adaptive-output-feedback", t_final=2, estimator="least-squares")
    assert ls["estimator"] == "least-squares"
    with pytest.raises(ValueError, match='estimator is only read by controller="adaptive-output-feedback"'):
        backstep.simulate("adaptive", estimator="gradient")
    with pytest.raises(ValueError, match="gradient or least-squares"):
        backstep.simulate("adaptive-output-feedback", estimator="kalman")
    with pytest.raises(ValueError, match="q ≠ 0"):
        backstep.simulate("adaptive-output-feedback", q=0.0)
    with pytest.raises(ValueError, match="constant coefficients"):
        backstep.simulate("adaptive-output-feedback", ROOT / "experiments" / "varying.toml")


def test_adaptive_output_feedback_with_the_control_kernel_operator():
    """The guarded operator θ̂ ↦ ĝ in place of the Volterra solve: the same loop, converging
    beside the numerical one, with the guard's report."""
    kw = dict(n=100, t_final=30, allow_extrapolation=True)
    r = backstep.simulate("adaptive-output-feedback-neural", **kw)
    exact = backstep.simulate("adaptive-output-feedback", n=100, t_final=30)
    assert r["controller"] == "adaptive-output-feedback-neural" and r["gain_source"] == "neural"
    assert r["guard"]["checks"] == len(r["t"]) and r["guard"]["fallbacks"] == 0
    assert r["final_norm"] < 1e-6 and exact["final_norm"] < 1e-6
    # The transients agree while the norm is large (0.24 % and 0.47 % apart at t = 5 and 10).
    for t in (5.0, 10.0):
        k = int(np.argmin(abs(r["t"] - t)))
        assert abs(r["norm"][k] / exact["norm"][k] - 1) < 0.02, (t, r["norm"][k], exact["norm"][k])
    bare = backstep.simulate("adaptive-output-feedback-neural", guard=False, **kw)
    assert "guard" not in bare and np.array_equal(bare["norm"], r["norm"])
    with pytest.raises(ValueError, match="guard_every is only read by"):
        backstep.simulate("adaptive-output-feedback", guard_every=2)


def _cli_summary(cli, tmp_path, *argv):
    """summary.json of ``backstep simulate ARGV`` (skips when the binary is not built)."""
    import json

    status, err = cli("simulate", *argv, "--out", str(tmp_path))
    assert status == 0, err
    return json.loads((tmp_path / "summary.json").read_text())


def test_the_actuator_and_the_reflection_are_the_command_lines(cli, tmp_path):
    """``reflection``, ``keep_reflection`` and ``actuator={...}`` run what the flags run, every
    key but the timings equal."""
    py = backstep.simulate(
        "exact", t_final=2, reflection=0.3, keep_reflection=0.1,
        actuator={"delay": 0.0125, "hold": 0.01, "saturation": 3.0, "rate_limit": 20.0},
    )
    ref = _cli_summary(
        cli, tmp_path, "--controller", "exact", "--t-final", "2", "--reflection", "0.3",
        "--keep-reflection", "0.1", "--input-delay", "0.0125", "--hold", "0.01",
        "--saturation", "3", "--rate-limit", "20",
    )
    for key, want in ref.items():
        if key in TIMINGS:
            continue
        if isinstance(want, list):
            np.testing.assert_array_equal(py[key], want, err_msg=key)
        else:
            assert py[key] == want, key
    a = py["actuator"]
    assert a["delay"] == 0.0125 and a["hold"] == 0.01 and a["trigger"] == "periodic"
    # The paper's exact law asks for |U| up to 4.1: the bound of 3 is reached.
    assert a["saturated_fraction"] > 0
    assert a["events"] == py["steps"] // 2 + 1 and a["min_event_interval"] == 0.01
    assert py["config"]["sim"]["plant"]["reflection"] == 0.3


def test_the_actuator_dict_replaces_the_configs_keys_one_by_one():
    cfg = {"actuator": {"delay": 0.01, "trigger": {"theta": 2.0}}}
    both = backstep.simulate("exact", cfg, t_final=1, actuator={"saturation": 2.0, "trigger": {"kind": "event"}})
    assert both["config"]["actuator"] == {
        "delay": 0.01, "hold": 0.0, "saturation": 2.0, "sensor_delay": 0.0,
        "trigger": {**both["config"]["actuator"]["trigger"], "kind": "event", "theta": 2.0},
    }
    assert both["actuator"]["trigger"] == "event" and both["actuator"]["events"] < both["steps"] + 1
    # The same run from the config alone, and the trigger's kind as a string.
    whole = {"actuator": {"delay": 0.01, "saturation": 2.0, "trigger": {"kind": "event", "theta": 2.0}}}
    np.testing.assert_array_equal(backstep.simulate("exact", whole, t_final=1)["norm"], both["norm"])
    short = backstep.simulate("exact", t_final=1, actuator={"trigger": "event"})
    assert short["actuator"]["trigger"] == "event"
    # An empty dict is the ideal actuator, bit for bit.
    np.testing.assert_array_equal(
        backstep.simulate("exact", t_final=1, actuator={})["norm"], backstep.simulate("exact", t_final=1)["norm"]
    )


def test_keeping_part_of_the_reflection_restores_robustness_to_a_delay():
    """Pure transport, rho = 0.6, delta = 2 dt at dt = dx (exact characteristics): full
    cancellation grows (|q|(|rho| + |rho - rho~|) = 1.2 > 1), keeping 0.3 decays (0.9 < 1)."""
    kw = dict(lam=1, mu=1, q=1, m=[0, 0, 0, 0], n=100, dt=0.01, t_final=30, scheme="upwind",
              reflection=0.6, actuator={"delay": 0.02})
    cancel = backstep.simulate("exact", keep_reflection=0.0, **kw)
    keep = backstep.simulate("exact", keep_reflection=0.3, **kw)
    assert cancel["growth_window"] == [15.0, 30.0]
    assert cancel["growth_rate"] > 0.03 and keep["growth_rate"] < -0.03, (cancel["growth_rate"], keep["growth_rate"])
    # Without the delay full cancellation is at zero after the travel time 2.
    ideal = backstep.simulate("exact", **{**kw, "actuator": None, "t_final": 3})
    assert ideal["norm"][-1] < 1e-10


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(actuator={"dealy": 0.1}), "actuator: unknown field `dealy`"),
        (dict(actuator={"delay": "long"}), "actuator: invalid type: string \"long\", expected a number"),
        (dict(actuator=0.1), "actuator must be a dict of the [actuator] table's keys, not 0.1"),
        (dict(actuator={"delay": -1.0}), "the input delay must be a finite number ≥ 0"),
        (dict(actuator={"hold": 0.0075}), "whole number of control steps dt"),
        (dict(actuator={"trigger": "sometimes"}), "unknown variant `sometimes`"),
        (dict(actuator={"sensor_delay": 0.01}), "sensor_delay=0.01 is only read by the output-feedback controllers"),
        (dict(reflection=float("nan")), "reflection"),
        (dict(reflection=0.5, controller="adaptive"), "controller=\"adaptive\" does not support"),
        (dict(keep_reflection=0.2, controller="adaptive"), "keep_reflection=0.2 is only read by controller=\"exact\""),
    ],
)
def test_bad_actuation_settings_are_one_line_errors(kwargs, needle):
    kwargs = {"controller": "exact", "t_final": 0.1, **kwargs}
    with pytest.raises(ValueError) as info:
        backstep.simulate(kwargs.pop("controller"), **kwargs)
    assert needle in str(info.value) and "\n" not in str(info.value), str(info.value)


def test_an_nm_system_refuses_the_actuation_keywords():
    system = ROOT / "experiments" / "nm-2plus2.toml"
    for kw, given in ((dict(reflection=0.5), "reflection=0.5"), (dict(actuator={"delay": 0.1}), "actuator={'delay': 0.1}")):
        with pytest.raises(ValueError) as info:
            backstep.simulate("exact", system, **kw)
        assert f"got {given}" in str(info.value), str(info.value)
