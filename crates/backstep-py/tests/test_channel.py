"""The channel environment (backstep/ChannelSaintVenant-v0): Gymnasium's checker on the
single environment and on a vector environment's sub-environment, the baselines on the preset
reach (backstepping settles it, the open loop does not), a gate asked for more than the flow
can carry ends the episode with its reason and charge, pickling mid-episode, the refusals."""

import pickle
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env, data_equivalence  # noqa: E402

import backstep.gym as bgym  # noqa: E402
from backstep.channel import Q_STAR, ChannelSaintVenantEnv  # noqa: E402

CHANNEL = "backstep/ChannelSaintVenant-v0"


@pytest.mark.parametrize(
    "kwargs", [{}, dict(cells=60, T=20.0, random_amplitude=(-0.1, 0.2), sensor_noise=0.05), dict(nodes=11, dt=1.0)]
)
def test_the_checker_passes_on_the_single_env_and_a_sub_environment(kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker's advice on boxes
        check_env(gymnasium.make(CHANNEL, **kwargs).unwrapped, skip_render_check=True)
        vec = bgym.make_vec(CHANNEL, num_envs=2, **kwargs)
        check_env(vec.single, skip_render_check=True)
    frame = ChannelSaintVenantEnv(render_mode="rgb_array", **kwargs)
    frame.reset(seed=0)
    assert frame.render().shape == (240, 400, 3)


def episode(env, policy):
    env.reset(seed=0)
    total = 0.0
    while True:
        _, reward, terminated, truncated, info = env.step(getattr(env, policy)())
        total += reward
        if terminated or truncated:
            return total, terminated, info


def test_backstepping_settles_the_preset_reach_and_the_open_loop_does_not():
    """Measured: backstepping ends at deviation 7.4e-8 at T = 2400 s (9600 steps, a = 0.1),
    the open loop at 4.0e-2 (the wave's mass stays in the reach)."""
    env = ChannelSaintVenantEnv()
    back, terminated, info = episode(env, "backstepping_action")
    assert not terminated and info["time"] == pytest.approx(2400.0) and info["deviation"] < 1e-6
    open_loop, terminated, info = episode(env, "open_loop_action")
    assert not terminated and info["deviation"] > 1e-2
    assert back > 2 * open_loop  # returns are negative: backstepping's is less than half as bad


def test_a_choked_gate_ends_the_episode_with_its_reason_and_charge():
    env = ChannelSaintVenantEnv(cells=60)
    obs0, info0 = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.array([1.2 * Q_STAR]))
    assert terminated and not truncated
    assert info["reason"].startswith("invalid parameter gate discharge = ") and "subcritical" in info["reason"]
    np.testing.assert_array_equal(obs, obs0)
    assert reward == -info0["deviation"] * 9600 and info["time"] == 0.0
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(np.array([Q_STAR]))


def test_the_env_pickles_mid_episode():
    env = ChannelSaintVenantEnv(cells=60, random_amplitude=(0.0, 0.15), sensor_noise=0.1)
    env.reset(seed=4)
    for _ in range(30):
        env.step(env.output_feedback_action())
    twin = pickle.loads(pickle.dumps(env))
    for _ in range(30):
        a = env.output_feedback_action()
        assert data_equivalence(env.step(a), twin.step(a), exact=True)
    assert data_equivalence(env.reset(seed=1), twin.reset(seed=1), exact=True)


@pytest.mark.parametrize(
    "kwargs, kind, message",
    [
        (dict(amplitude=1.0), ValueError, r"amplitude must lie in \(-1, 1\), got 1.0"),
        (dict(amplitude=0.5), ValueError, "supercritical"),
        (dict(random_amplitude=(0.0, 0.5)), ValueError, "supercritical"),
        (dict(cells=3), ValueError, "cells must be an integer >= 4"),
        (dict(nodes=5.5), TypeError, "nodes must be an integer >= 5, got 5.5"),
        (dict(dt=0.0), ValueError, "dt must be > 0"),
    ],
)
def test_bad_settings_are_refused_by_name(kwargs, kind, message):
    with pytest.raises(kind, match=message):
        ChannelSaintVenantEnv(**kwargs)
