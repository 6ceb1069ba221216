"""The nonlinear traffic environment and runs on the nonlinear plants: the checker passes,
resets are seeded, an episode lasts T, and the baselines rank as they should."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import backstep

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import backstep.gym  # noqa: E402,F401
from backstep.traffic import Q_STAR, TrafficARZEnv  # noqa: E402

TRAFFIC = Path(__file__).resolve().parents[3] / "experiments" / "traffic-arz.toml"


def test_the_traffic_environment_passes_the_checker_and_is_registered():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(TrafficARZEnv(T=5.0), skip_render_check=True)
    env = gymnasium.make("backstep/TrafficARZ-v0", T=2.0)
    obs, info = env.reset(seed=3)
    assert obs.shape == (102,) and env.observation_space.contains(obs)
    # The benchmark's wave: the density within 10 % of 0.12 veh/m, the speed of the flow q*.
    rho, v = obs[:51], obs[51:]
    assert np.all(np.abs(rho / 0.12 - 1) <= 0.1 + 1e-9)
    assert np.allclose(rho * v, Q_STAR, rtol=2e-2)


def test_an_episode_lasts_t_final_not_t_over_dt_seconds():
    env = TrafficARZEnv(T=10.0)
    env.reset(seed=0)
    steps, truncated = 0, False
    while not truncated:
        _, reward, terminated, truncated, info = env.step(env.open_loop_action())
        assert not terminated and reward < 0
        steps += 1
    assert steps == 40 and abs(info["time"] - 10.0) < 1e-9


def test_resets_are_seeded():
    env = TrafficARZEnv(T=1.0, random_amplitude=(0.05, 0.15), sensor_noise=0.01)
    a, ia = env.reset(seed=7)
    b, ib = env.reset(seed=7)
    c, ic = env.reset(seed=8)
    assert np.array_equal(a, b) and ia["amplitude"] == ib["amplitude"]
    assert ia["amplitude"] != ic["amplitude"]
    with pytest.raises(ValueError, match="jam density"):
        TrafficARZEnv(random_amplitude=(0.1, 0.5))


def returns(policy: str, seeds=(0, 1, 2)) -> float:
    env = TrafficARZEnv(random_amplitude=(0.05, 0.15))
    total = []
    for s in seeds:
        env.reset(seed=s)
        ret, done = 0.0, False
        while not done:
            action = getattr(env, policy)()
            _, r, term, trunc, _ = env.step(action)
            ret += r
            done = term or trunc
        total.append(ret)
    return float(np.mean(total))


def test_backstepping_beats_output_feedback_beats_the_open_loop():
    bs, of, ol = (returns(p) for p in ("backstepping_action", "output_feedback_action", "open_loop_action"))
    assert bs > of > ol, (bs, of, ol)


def test_simulate_runs_the_nonlinear_road():
    r = backstep.simulate("exact", config=str(TRAFFIC), plant="nonlinear", t_final=20.0)
    assert r["plant"] == "nonlinear"
    assert r["deviation"].shape == r["t"].shape
    assert r["density"].shape == (len(r["field_t"]), 200)
    assert abs(r["density"][0].mean() - 120.0) < 5.0  # veh/km
    lin = backstep.simulate("exact", config=str(TRAFFIC), t_final=20.0)
    assert "deviation" not in lin
    with pytest.raises(ValueError, match="nonlinear"):
        backstep.simulate("exact", plant="curved")
    with pytest.raises(ValueError, match=r"\[model\]"):
        backstep.simulate("exact", plant="nonlinear", t_final=0.1)
    # A dict config with a [model] derives its plant as a file does.
    d = backstep.simulate("exact", config={"sim": {"n": 50, "dt": 0.25, "t_final": 5.0}, "model": {"kind": "arz"}}, plant="nonlinear")
    assert d["plant"] == "nonlinear"


OPTION_SETS = [
    {},
    {"random_amplitude": (0.05, 0.15)},
    {"sensor_noise": 0.05, "nodes": 11, "cells": 40},
    {"amplitude": -0.2, "tau": 30.0, "dt": 0.5},
    {"render_mode": "rgb_array"},
]


@pytest.mark.parametrize("options", OPTION_SETS)
def test_every_option_set_passes_the_checker(options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(TrafficARZEnv(T=3.0, **options), skip_render_check=True)


def test_render_modes_and_pickling():
    import pickle

    assert TrafficARZEnv(T=2.0, render_mode=None).render_mode is None
    env = TrafficARZEnv(T=5.0, render_mode="rgb_array", random_amplitude=(0.05, 0.15))
    env.reset(seed=4)
    env.step(np.array([1.1]))
    frame = env.render()
    assert frame.shape == (240, 400, 3) and frame.dtype == np.uint8
    with pytest.raises(ValueError, match="unknown render_mode 'human'"):
        TrafficARZEnv(render_mode="human")
    # A pickled environment continues exactly where the original is (its episode replayed).
    for _ in range(3):
        env.step(env.backstepping_action())
    copy = pickle.loads(pickle.dumps(env))
    for _ in range(4):
        a = env.step(env.output_feedback_action())
        b = copy.step(copy.output_feedback_action())
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
    # The generator travels too: the next resets draw the same amplitudes.
    assert env.reset()[1]["amplitude"] == copy.reset()[1]["amplitude"]
    fresh = pickle.loads(pickle.dumps(TrafficARZEnv(T=1.0)))
    with pytest.raises(gymnasium.error.ResetNeeded):
        fresh.step(np.array([Q_STAR]))


@pytest.mark.parametrize(
    "action, message",
    [
        (np.full(5, Q_STAR), r"the action must be an array of shape \(1,\) \(the outlet flow in veh/s\), got shape \(5,\)"),
        (np.zeros(0), r"got shape \(0,\)"),
        (Q_STAR, r"got shape \(\)"),
        (None, "got None"),
        (np.array([np.nan]), "and finite, got nan"),
        ("fast", "got 'fast'"),
    ],
)
def test_an_action_of_another_shape_or_not_finite_is_refused(action, message):
    env = TrafficARZEnv(T=2.0)
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(np.array([Q_STAR]))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_an_action_outside_the_box_is_clipped_and_said():
    env = TrafficARZEnv(T=2.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([-5.0]))
    assert info["clipped"] and info["outlet_flow"] == 0.8 * Q_STAR
    _, _, _, _, info = env.step(np.array([Q_STAR]))
    assert not info["clipped"] and info["outlet_flow"] == Q_STAR


@pytest.mark.parametrize(
    "kwargs, kind, message",
    [
        ({"random_amplitude": 0.1}, TypeError, r"random_amplitude must be a pair \(low, high\) of numbers, got 0.1"),
        ({"random_amplitude": (0.2, 0.1)}, ValueError, "low <= high"),
        ({"nodes": 5.5}, TypeError, r"nodes must be an integer >= 5, got 5.5 \(float\)"),
        ({"nodes": 4}, ValueError, "nodes must be an integer >= 5, got 4"),
        ({"cells": -1}, ValueError, "cells must be an integer >= 4, got -1"),
        ({"cells": 10**6}, ValueError, "cells must be an integer <= 100000, got 1000000"),
        ({"cells": 100000, "T": 1e5}, ValueError, "finite-volume cell updates"),
        ({"T": float("nan")}, ValueError, "T must be finite, got nan"),
        ({"T": 0.1}, ValueError, "T must be at least one step dt = 0.25, got 0.1"),
        ({"dt": "fast"}, TypeError, "dt must be a number, got 'fast'"),
        ({"amplitude": 0.4}, ValueError, r"amplitude must lie in \(-1/3, 1/3\)"),
        ({"sensor_noise": -1}, ValueError, "sensor_noise must be >= 0, got -1.0"),
        ({"tau": 0}, ValueError, "tau must be > 0, got 0.0"),
        ({"hold": 0.3}, ValueError, r"hold must be a whole number of steps dt = 0.25"),
        ({"saturation": -0.1}, ValueError, "saturation must be > 0, got -0.1"),
    ],
)
def test_bad_settings_are_refused_by_name(kwargs, kind, message):
    with pytest.raises(kind, match=message):
        TrafficARZEnv(**kwargs)


def test_bad_reset_options_are_refused():
    env = TrafficARZEnv(T=1.0)
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"amp": 0.1})
    with pytest.raises(ValueError, match="reset option amplitude must lie in"):
        env.reset(options={"amplitude": 0.5})
    assert env.reset(options={"amplitude": 0.2})[1]["amplitude"] == 0.2


def test_the_raw_episode_refuses_a_negative_outlet_flow():
    episode = backstep.NonlinearEpisode()
    with pytest.raises(ValueError, match="invalid parameter outlet flow = -5: must be at least 0 veh/s"):
        episode.step(-5.0)
    with pytest.raises(ValueError, match="the action NaN is not finite"):
        episode.step(float("nan"))
    with pytest.raises(TypeError, match="value must be a number, got None"):
        episode.step(None)
    with pytest.raises(ValueError, match="seed must be an integer with 0 ≤ seed < 2\\*\\*64, got -1"):
        backstep.NonlinearEpisode(seed=-1)


def test_a_road_filled_past_jam_density_stops_with_the_density_named():
    # The outlet closed, the inflow q* still held: the queue reaches the inlet after about
    # 16 s, where no physical state takes q* in. The raw episode raises there.
    episode = backstep.NonlinearEpisode(amplitude=0.0)
    steps = 0
    with pytest.raises(backstep.DivergedError, match="the state left the physical domain") as info:
        for steps in range(1, 961):
            episode.step(0.0)
            rho, v = episode.fields()
            assert rho.max() <= 0.16 * (1 + 1e-9) and v.min() >= -1e-9 * 40
    assert "density ρ" in str(info.value) and "jam density ρ_m = 0.16" in str(info.value)
    assert 40 < steps < 100, steps


def test_the_environment_ends_an_episode_that_leaves_the_physical_domain():
    # Held at the box's lowest outflow, 0.8 q*, the road fills: the episode terminates on its
    # last physical state, the reason named, charged its deviation until T.
    env = TrafficARZEnv()
    obs, _ = env.reset(seed=0)
    for k in range(960):
        obs, reward, terminated, truncated, info = env.step(np.array([0.0]))
        assert env.observation_space.contains(obs) and obs[:51].max() <= 0.16 * (1 + 1e-9)
        if terminated:
            break
    assert terminated and not truncated and k < 959
    assert "above the jam density" in info["reason"] and info["clipped"]
    assert reward == pytest.approx(-info["deviation"] * round((240.0 - info["time"]) / 0.25))
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(np.array([Q_STAR]))


def test_the_outlet_actuator_acts_in_veh_per_second_around_the_equilibrium():
    """A delay of 2 steps (q* before the first action) and a saturation of 2 % of q* around
    it: the outlet sees q* + clip(command - q*, ±0.02 q*) two steps late; a hold of 1 s
    changes it every 4 steps; the episode replays through pickling."""
    import pickle

    rest = TrafficARZEnv(T=5.0, cells=40).open_loop_action()[0]
    env = TrafficARZEnv(T=5.0, cells=40, delay=0.5, saturation=0.02 * Q_STAR)
    env.reset(seed=0)
    commands = [1.2 * Q_STAR if k % 3 else 0.9 * Q_STAR for k in range(20)]
    infos = [env.step(np.array([c]))[4] for c in commands[:10]]
    twin = pickle.loads(pickle.dumps(env))
    for c in commands[10:]:
        a, b = env.step(np.array([c])), twin.step(np.array([c]))
        np.testing.assert_array_equal(a[0], b[0])
        assert a[4] == b[4]
        infos.append(a[4])
    assert [i["command"] for i in infos] == commands
    want = [rest] * 2 + [rest + np.copysign(0.02 * Q_STAR, c - rest) for c in commands[:-2]]
    np.testing.assert_allclose([i["outlet_flow"] for i in infos], want, rtol=1e-15)
    assert [i["saturated"] for i in infos] == [False] * 2 + [True] * 18
    held = TrafficARZEnv(T=5.0, cells=40, hold=1.0)
    held.reset(seed=0)
    flows = [held.step(held.backstepping_action())[4]["outlet_flow"] for _ in range(12)]
    assert all(flows[k] == flows[k - k % 4] for k in range(12)) and len(set(flows)) == 3
