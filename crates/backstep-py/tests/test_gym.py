"""The Gymnasium environment: the checker passes, resets are seeded, the baseline policy
reproduces the `exact` closed loop bit for bit, and backstep imports without gymnasium."""

import subprocess
import sys
import warnings

import numpy as np
import pytest

import backstep

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import backstep.gym as bgym  # noqa: E402


def test_the_environment_passes_the_gymnasium_checker():
    for env in (bgym.HyperbolicEnv(), bgym.HyperbolicEnv(normalize=True, n=20, T=1.0)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # recommendations (e.g. a [-1, 1] action box)
            check_env(env, skip_render_check=True)
    env = gymnasium.make("backstep/Hyperbolic2x2-v0", n=20, T=0.5)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (2, 21) and env.observation_space.contains(obs)


def test_resets_are_seeded():
    env = bgym.HyperbolicEnv(n=20)
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    c, _ = env.reset(seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    psi0 = np.linspace(0, 1, 21)
    d, _ = env.reset(options={"psi0": psi0, "phi0": -psi0})
    np.testing.assert_array_equal(d, [psi0, -psi0])


def test_the_baseline_policy_is_the_exact_controller():
    """From the paper's initial state, the policy's U at every step equals simulate('exact'),
    and the reward is -(||psi||^2 + ||phi||^2) dt of the state after the step."""
    ref = backstep.simulate("exact", t_final=3.0)
    env = bgym.HyperbolicEnv(T=3.0, reset_init_condition_func=bgym.paper_init)
    policy = bgym.BacksteppingPolicy(env)
    obs, _ = env.reset(seed=0)
    us, rewards, energies = [], [], []
    truncated = terminated = False
    while not (truncated or terminated):
        action = policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        us.append(info["u"])
        rewards.append(reward)
        energies.append(bgym.l2_norm(obs[0], 1 / 50) ** 2 + bgym.l2_norm(obs[1], 1 / 50) ** 2)
    assert len(us) == 600 and truncated and not terminated
    np.testing.assert_array_equal(us, ref["u"][:-1])
    np.testing.assert_allclose(rewards, -np.array(energies) * 0.005, rtol=1e-12)
    # The loop records the norms with phi(1) already at the next U; the observation still
    # holds the U of the step, so the two differ in that one grid value only.
    energy = ref["psi_norm"][1:] ** 2 + ref["phi_norm"][1:] ** 2
    np.testing.assert_allclose(rewards, -energy * 0.005, rtol=1e-3)
    # Past the transport time 1/lam + 1/mu = 2 the state is down to discretisation level.
    assert info["norm"] < 1e-3 * ref["norm"][0]


def test_open_loop_blows_up_and_terminates():
    env = bgym.HyperbolicEnv(m=(3, 3, 3, 3), T=30.0, max_state_value=1e6)
    obs, _ = env.reset(seed=0)
    for k in range(6000):
        obs, reward, terminated, truncated, _ = env.step(np.zeros(1))
        if terminated:
            break
    assert terminated and not truncated and k < 5999
    assert env.observation_space.contains(obs) and np.isfinite(reward)


def test_backstep_imports_without_gymnasium():
    code = (
        "import sys; sys.modules['gymnasium'] = None\n"
        "import backstep; backstep.kernels(n=4)\n"
        "try:\n import backstep.gym\nexcept ImportError as e:\n print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "backstep.gym needs gymnasium: pip install gymnasium" in out.stdout
