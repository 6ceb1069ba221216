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


OPTION_SETS = [
    {},
    {"normalize": True, "n": 20, "T": 1.0},
    {"observation": "anti-collocated", "sensor_noise": 0.1, "n": 20, "T": 1.0},
    {"observation": "collocated", "scheme": "upwind", "n": 20, "T": 1.0},
    {"render_mode": "rgb_array", "n": 20, "T": 1.0, "reset_init_condition_func": bgym.paper_init},
    {"config": {"lambda": "1 + x", "mu": 2.0, "q": 1.0, "m": [0.4, 0.6, 1.0, 0.8]}, "n": 20, "T": 1.0},
    {"delay": 0.0125, "hold": 0.01, "saturation": 2.0, "rate_limit": 50.0, "n": 20, "T": 1.0},
]


@pytest.mark.parametrize("options", OPTION_SETS)
def test_every_option_set_passes_the_gymnasium_checker(options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # recommendations (e.g. a [-1, 1] action box)
        check_env(bgym.HyperbolicEnv(**options), skip_render_check=True)


def test_the_environment_is_registered():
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


def test_render_bad_settings_resets_and_pickling():
    import pickle

    env = gymnasium.make("backstep/Hyperbolic2x2-v0", render_mode="rgb_array", n=20, T=1.0)
    env.reset(seed=3)
    env.step(np.array([0.5]))
    frame = env.render()
    assert frame.shape == (240, 400, 3) and frame.dtype == np.uint8
    assert (frame == (31, 119, 180)).all(axis=-1).any() and (frame == (214, 39, 40)).all(axis=-1).any()
    with pytest.raises(ValueError, match="dt must be > 0, got -1.0"):
        bgym.HyperbolicEnv(dt=-1)
    with pytest.raises(ValueError, match="unknown render_mode"):
        bgym.HyperbolicEnv(render_mode="movie")
    raw = bgym.HyperbolicEnv(n=20, T=1.0)
    with pytest.raises(gymnasium.error.ResetNeeded):
        raw.step(np.array([0.0]))
    # One option given: the other comes from the initial-condition function; numbers broadcast.
    obs, _ = raw.reset(seed=1, options={"psi0": 0.0})
    np.testing.assert_array_equal(obs[0], np.zeros(21))
    with pytest.raises(ValueError, match="psi0 must be a number or 21 grid values"):
        raw.reset(options={"psi0": np.zeros(5)})
    with pytest.raises(ValueError, match="unknown reset options"):
        raw.reset(options={"psi": 0.0})
    # A pickled environment continues exactly where the original is.
    raw.reset(seed=5)
    raw.step(np.array([1.0]))
    copy = pickle.loads(pickle.dumps(raw))
    a = raw.step(np.array([0.3]))
    b = copy.step(np.array([0.3]))
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1]


def test_boundary_observations_with_seeded_noise():
    for observation, pick in (("anti-collocated", lambda s: s[1][0]), ("collocated", lambda s: s[0][-1])):
        env = bgym.HyperbolicEnv(n=20, T=1.0, observation=observation)
        full = bgym.HyperbolicEnv(n=20, T=1.0)
        obs, _ = env.reset(seed=2)
        state, _ = full.reset(seed=2)
        assert obs.shape == (1,) and env.observation_space.contains(obs)
        assert obs[0] == pick(state)
        obs, *_ = env.step(np.array([0.2]))
        state, *_ = full.step(np.array([0.2]))
        assert obs[0] == pick(state)
        with pytest.raises(ValueError, match="reads the whole state"):
            bgym.BacksteppingPolicy(env)
    noisy = [bgym.HyperbolicEnv(n=20, observation="anti-collocated", sensor_noise=0.1) for _ in range(2)]
    a = [noisy[0].reset(seed=9)[0][0], noisy[0].step(np.array([0.0]))[0][0]]
    b = [noisy[1].reset(seed=9)[0][0], noisy[1].step(np.array([0.0]))[0][0]]
    assert a == b and a[0] != bgym.HyperbolicEnv(n=20, observation="anti-collocated").reset(seed=9)[0][0]
    with pytest.raises(ValueError, match="unknown observation"):
        bgym.HyperbolicEnv(observation="middle")


@pytest.mark.parametrize(
    "action, message",
    [
        (np.zeros(3), r"the action must be an array of shape \(1,\) \(the boundary value U\), got shape \(3,\)"),
        (np.zeros(0), r"got shape \(0,\)"),
        (0.5, r"got shape \(\)"),
        (None, "got None"),
        (np.array([np.inf]), "and finite, got inf"),
    ],
)
def test_an_action_of_another_shape_or_not_finite_is_refused(action, message):
    env = bgym.HyperbolicEnv(n=20, T=1.0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


@pytest.mark.parametrize(
    "kwargs, kind, message",
    [
        ({"n": 5.5}, TypeError, r"n must be an integer >= 2, got 5.5 \(float\)"),
        ({"T": float("inf")}, ValueError, "T must be finite, got inf"),
        ({"dt": None}, TypeError, "dt must be a number, got None"),
        ({"sensor_noise": -0.1}, ValueError, "sensor_noise must be >= 0, got -0.1"),
        ({"max_control_value": 0}, ValueError, "max_control_value must be > 0, got 0.0"),
        ({"normalize": 1}, TypeError, "normalize must be True or False, got 1"),
        ({"m": [1, 2, 3]}, ValueError, "m needs exactly four values"),
        ({"delay": -0.1}, ValueError, "delay must be >= 0, got -0.1"),
        ({"hold": 0.0075}, ValueError, r"hold must be a whole number of steps dt = 0.005 \(at most 1e8\), got 0.0075"),
        ({"hold": 0.001}, ValueError, r"hold must be at least one step dt = 0.005 \(0: no hold\), got 0.001"),
        ({"saturation": 0}, ValueError, "saturation must be > 0, got 0.0"),
        ({"rate_limit": "fast"}, TypeError, "rate_limit must be a number, got 'fast'"),
        ({"delay": 1e7}, ValueError, "delay must be at most 1e8 steps dt"),
    ],
)
def test_bad_settings_are_refused_by_name(kwargs, kind, message):
    with pytest.raises(kind, match=message):
        bgym.HyperbolicEnv(**kwargs)


def test_an_action_beyond_the_bound_is_clipped_and_said():
    env = bgym.HyperbolicEnv(n=20, T=1.0, max_control_value=2.0)
    env.reset(seed=0)
    assert env.step(np.array([5.0]))[4]["clipped"] and env.step(np.array([5.0]))[4]["u"] == 2.0
    assert not env.step(np.array([1.5]))[4]["clipped"]


def run_policy(env, steps=None):
    """The backstepping baseline's episode from the paper's state: the infos of every step."""
    policy = bgym.BacksteppingPolicy(env)
    obs, _ = env.reset(seed=0)
    infos, done = [], False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        infos.append(info)
        done = terminated or truncated or (steps is not None and len(infos) == steps)
    return infos


def test_the_actuator_is_the_closed_loops_bit_for_bit():
    """The baseline through delay, hold, rate limit and saturation computes at every step the
    U of simulate('exact', actuator=...), whose plant sees what reached the env's."""
    settings = {"delay": 0.0125, "hold": 0.01, "saturation": 3.0, "rate_limit": 20.0}
    ref = backstep.simulate("exact", t_final=3.0, actuator=settings)
    env = bgym.HyperbolicEnv(T=3.0, reset_init_condition_func=bgym.paper_init, **settings)
    infos = run_policy(env)
    assert len(infos) == 600
    np.testing.assert_array_equal([i["command"] for i in infos], ref["u"][:-1])
    # The summary counts the sample at t = T too (601 in all), which acts on no step here.
    for key, flag in (("saturated_fraction", "saturated"), ("rate_limited_fraction", "rate_limited")):
        here = sum(i[flag] for i in infos)
        assert here > 0 and round(ref["actuator"][key] * 601) - here in (0, 1), key
    assert all(abs(i["u"]) <= 3.0 for i in infos)
    assert all(abs(a["u"] - b["u"]) <= 20.0 * 0.005 * (1 + 1e-12) for a, b in zip(infos, infos[1:]))


def test_hold_delay_and_saturation_shape_what_reaches_the_plant():
    kw = dict(n=20, T=0.5, reset_init_condition_func=bgym.paper_init)
    free = [i["u"] for i in run_policy(bgym.HyperbolicEnv(**kw))]
    assert "command" not in run_policy(bgym.HyperbolicEnv(**kw), steps=1)[0]
    held = run_policy(bgym.HyperbolicEnv(hold=0.02, **kw))
    u, command = np.array([i["u"] for i in held]), np.array([i["command"] for i in held])
    # U changes only every H = 4 steps, to the command of that step.
    for k in range(len(u)):
        assert u[k] == command[k - k % 4], k
    assert len(set(u)) == len(u) // 4
    # A delay of 2 steps shifts the command (U = 0 before); 1.5 steps interpolates.
    for delay, expect in ((0.01, lambda c, k: c[k - 2] if k >= 2 else 0.0),
                          (0.0075, lambda c, k: (0.5 * c[k - 1] if k >= 1 else 0.0) + (0.5 * c[k - 2] if k >= 2 else 0.0))):
        infos = run_policy(bgym.HyperbolicEnv(delay=delay, **kw))
        c = [i["command"] for i in infos]
        np.testing.assert_array_equal([i["u"] for i in infos], [expect(c, k) for k in range(len(c))])
    # The saturation cuts |U| to its bound and says where.
    bound = 0.5 * max(abs(v) for v in free)
    sat = run_policy(bgym.HyperbolicEnv(saturation=bound, **kw))
    for i in sat:
        assert i["saturated"] == (abs(i["command"]) > bound)
        assert i["u"] == (np.copysign(bound, i["command"]) if i["saturated"] else i["command"])
    assert any(i["saturated"] for i in sat)


def test_an_actuated_env_pickles_mid_episode():
    import pickle

    env = bgym.HyperbolicEnv(n=20, T=1.0, delay=0.0125, hold=0.01, rate_limit=30.0, reset_init_condition_func=bgym.paper_init)
    policy = bgym.BacksteppingPolicy(env)
    obs, _ = env.reset(seed=0)
    for _ in range(7):
        obs, *_ = env.step(policy(obs))
    twin = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        a = env.step(policy(obs))
        b = twin.step(policy(obs))
        obs = a[0]
        np.testing.assert_array_equal(a[0], b[0])
        assert a[4] == b[4]
