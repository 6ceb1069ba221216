"""The native vector environments: a batch of K equals K single environments behind
Gymnasium's own SyncVectorEnv (same seeds, same next-step autoreset) bit for bit, on one and
two threads; the batched baselines equal the single ones row by row; the registration, the
seeding, the masks of info and the refusals."""

import copy
import os
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import data_equivalence  # noqa: E402
from gymnasium.vector import AutoresetMode, SyncVectorEnv  # noqa: E402

import backstep.gym as bgym  # noqa: E402
from backstep.traffic import Q_STAR  # noqa: E402
from backstep.vector import ChannelSaintVenantVectorEnv, HyperbolicVectorEnv, TrafficARZVectorEnv  # noqa: E402

TRAFFIC = "backstep/TrafficARZ-v0"
CHANNEL = "backstep/ChannelSaintVenant-v0"
HYPERBOLIC = "backstep/Hyperbolic2x2-v0"

# (id, kwargs, K, steps, policy): short episodes so that autoresets happen mid-run; random
# amplitudes and sensor noise so that every sub-environment draws from its own generator.
CASES = {
    "traffic": (TRAFFIC, dict(T=2.0, cells=60, random_amplitude=(-0.2, 0.3), sensor_noise=0.05), 5, 20, "mixed"),
    # Held at the box's lowest outflow the road fills and leaves its physical domain.
    "traffic-diverges": (TRAFFIC, dict(cells=40, amplitude=0.3, random_amplitude=(0.25, 0.3)), 3, 200, "closed"),
    # Random gate discharges above about 1.045 q choke the gate: terminated, then autoreset.
    "channel": (CHANNEL, dict(T=1.5, cells=60, random_amplitude=(-0.15, 0.15), sensor_noise=0.05), 4, 60, "mixed"),
    "hyperbolic": (HYPERBOLIC, dict(n=20, T=0.1), 4, 50, "mixed"),
    "hyperbolic-noise": (
        HYPERBOLIC,
        dict(n=20, T=0.06, observation="anti-collocated", sensor_noise=0.1, normalize=True, scheme="upwind"),
        3, 40, "random",
    ),
    # The actuator between action and plant (a delay of 1.5 steps, a hold of 2, both bounds).
    "traffic-actuator": (
        TRAFFIC,
        dict(T=2.0, cells=60, random_amplitude=(-0.2, 0.3), delay=0.375, hold=0.5, saturation=0.05 * Q_STAR, rate_limit=0.1),
        5, 20, "mixed",
    ),
    "hyperbolic-actuator": (
        HYPERBOLIC, dict(n=20, T=0.1, delay=0.0075, hold=0.01, saturation=3.0, rate_limit=200.0), 4, 50, "mixed",
    ),
    # The open loop with a low state bound: terminated, then autoreset.
    "hyperbolic-blows-up": (HYPERBOLIC, dict(n=20, T=5.0, max_state_value=20.0, max_control_value=50.0), 3, 120, "random"),
}


def actions(policy, envs, vec, rng, k):
    """The actions of a step: the baselines of the vector env (checked against the single
    envs row by row) or seeded random ones, some outside the box (clipped)."""
    space = vec.single_action_space
    lo, hi = float(space.low[0]), float(space.high[0])
    if policy == "closed":
        return np.zeros((vec.num_envs, 1))
    if policy == "mixed" and k % 2 == 0:
        a = vec.backstepping_action()
        if envs is None:
            return a
        single = np.stack([e.unwrapped.backstepping_action() if hasattr(e.unwrapped, "backstepping_action")
                           else bgym.BacksteppingPolicy(e.unwrapped)(e.unwrapped._state()) for e in envs.envs])
        assert data_equivalence(a, single, exact=True)
        return a
    width = hi - lo if np.isfinite(hi - lo) else 2.0
    return rng.uniform(lo - 0.1 * width, hi + 0.1 * width, size=(vec.num_envs, 1))


def compare(case):
    """Step the native vector env and a SyncVectorEnv of single envs side by side; every
    output must be the same bits."""
    env_id, kwargs, k, steps, policy = CASES[case]
    vec = bgym.make_vec(env_id, num_envs=k, **kwargs)
    sync = SyncVectorEnv([lambda: gymnasium.make(env_id, **kwargs) for _ in range(k)])
    assert vec.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    seeds = [11 * i + 3 for i in range(k)]
    a, b = vec.reset(seed=seeds), sync.reset(seed=seeds)
    assert data_equivalence(a, b, exact=True)
    rng = np.random.default_rng(0)
    ended = 0
    for step in range(steps):
        act = actions(policy, sync, vec, rng, step)
        a, b = vec.step(act), sync.step(act)
        assert data_equivalence(a, b, exact=True), (case, step, a, b)
        ended += int(np.sum(a[2] | a[3]))
        if step == steps // 2:
            # A partial reset: the masked sub-environment reseeded, the others untouched.
            mask = np.arange(k) == 1
            a = vec.reset(seed=[None, 99] + [None] * (k - 2), options={"reset_mask": mask.copy()})
            b = sync.reset(seed=[None, 99] + [None] * (k - 2), options={"reset_mask": mask.copy()})
            assert data_equivalence(a, b, exact=True), (case, "reset_mask", a, b)
    assert ended > 0, "no sub-environment ended: the autoreset went untested"
    return ended


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_batch_equals_the_single_environments_behind_sync_vector_env(case):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        compare(case)


@pytest.mark.parametrize("threads", [1, 2])
def test_the_batch_is_the_same_bits_on_one_and_two_threads(threads):
    """The rayon pool is sized once per process: each thread count in its own process."""
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); import test_vector as t\n"
        "for c in ('traffic', 'traffic-diverges', 'channel', 'hyperbolic'): t.compare(c)\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent)], env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-3000:]


def test_the_diverging_road_terminates_with_its_reason_and_charge():
    vec = bgym.make_vec(TRAFFIC, num_envs=2, cells=40, amplitude=0.0)
    vec.reset(seed=0)
    for _ in range(400):
        obs, reward, terminated, truncated, info = vec.step(np.zeros((2, 1)))
        if terminated.any():
            break
    assert terminated.all() and not truncated.any() and info["_reason"].all()
    assert "above the jam density" in info["reason"][0]
    left = np.round((240.0 - info["time"]) / 0.25)
    np.testing.assert_array_equal(reward, -info["deviation"] * left)
    # The next step resets both: reward 0, the first observation, the amplitude in info.
    obs, reward, terminated, truncated, info = vec.step(np.zeros((2, 1)))
    assert (reward == 0).all() and info["_amplitude"].all() and "outlet_flow" not in info


def test_registration_seeding_and_info_arrays():
    vec = gymnasium.make_vec(TRAFFIC, num_envs=3, vectorization_mode="vector_entry_point", T=1.0, cells=40)
    assert isinstance(vec.unwrapped, TrafficARZVectorEnv) and vec.unwrapped.num_envs == 3
    obs, info = vec.reset(seed=5)
    assert obs.shape == (3, 102) and vec.observation_space.contains(obs)
    # reset(seed=s) seeds sub-environment i with s + i, as Gymnasium's vector envs do.
    single = gymnasium.make(TRAFFIC, T=1.0, cells=40, random_amplitude=(-0.1, 0.1))
    v2 = bgym.make_vec(TRAFFIC, num_envs=3, T=1.0, cells=40, random_amplitude=(-0.1, 0.1))
    _, info = v2.reset(seed=5)
    for i in range(3):
        assert single.reset(seed=5 + i)[1]["amplitude"] == info["amplitude"][i]
    obs, reward, terminated, truncated, info = vec.step(np.full((3, 1), 2 * Q_STAR))
    assert reward.shape == terminated.shape == (3,) and terminated.dtype == np.bool_
    assert info["clipped"].all() and info["_clipped"].all() and (info["outlet_flow"] == 1.2 * Q_STAR).all()
    h = gymnasium.make_vec(HYPERBOLIC, num_envs=2, vectorization_mode="vector_entry_point", n=10)
    assert isinstance(h.unwrapped, HyperbolicVectorEnv)
    assert h.reset(seed=[1, None])[0].shape == (2, 2, 11)


def test_copy_false_returns_the_batch_array_and_copy_true_a_fresh_one():
    vec = bgym.make_vec(TRAFFIC, num_envs=2, cells=40)
    a, _ = vec.reset(seed=0)
    b = vec.step(vec.open_loop_action())[0]
    assert a is not b and not np.shares_memory(a, b)
    raw = bgym.make_vec(TRAFFIC, num_envs=2, cells=40, copy=False)
    a, _ = raw.reset(seed=0)
    b = raw.step(raw.open_loop_action())[0]
    assert a is b


def test_the_batched_baselines_equal_the_single_ones():
    kwargs = dict(cells=60, sensor_noise=0.1, random_amplitude=(-0.2, 0.2))
    vec = bgym.make_vec(TRAFFIC, num_envs=4, **kwargs)
    singles = [gymnasium.make(TRAFFIC, **kwargs).unwrapped for _ in range(4)]
    vec.reset(seed=[3, 1, 4, 1])
    for e, s in zip(singles, [3, 1, 4, 1]):
        e.reset(seed=s)
    for _ in range(6):
        for name in ("open_loop_action", "backstepping_action", "output_feedback_action"):
            batch = getattr(vec, name)()
            assert batch.shape == (4, 1)
            np.testing.assert_array_equal(batch, np.stack([getattr(e, name)() for e in singles]))
        act = vec.output_feedback_action()
        vec.step(act)
        for e, a in zip(singles, act):
            e.step(a)
    h = bgym.make_vec(HYPERBOLIC, num_envs=3, n=20)
    obs, _ = h.reset(seed=0)
    policy = bgym.BacksteppingPolicy(gymnasium.make(HYPERBOLIC, n=20))
    np.testing.assert_array_equal(h.backstepping_action(), np.stack([policy(o) for o in obs]))
    np.testing.assert_array_equal(h.open_loop_action(), np.zeros((3, 1)))


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: bgym.make_vec("backstep/Nope-v0", num_envs=2), "unknown environment 'backstep/Nope-v0'"),
        (lambda: bgym.make_vec(TRAFFIC, num_envs=0), "num_envs must be an integer >= 1, got 0"),
        (lambda: bgym.make_vec(TRAFFIC, num_envs=2, cells=3), "cells must be an integer >= 4"),
        (lambda: bgym.make_vec(HYPERBOLIC, num_envs=2, dt=-1.0), "dt must be > 0"),
    ],
)
def test_bad_settings_are_refused_by_name(make, message):
    with pytest.raises((ValueError, TypeError), match=message):
        make()


def test_bad_actions_seeds_and_steps_before_reset_are_refused():
    vec = bgym.make_vec(TRAFFIC, num_envs=2, cells=40)
    with pytest.raises(gymnasium.error.ResetNeeded):
        vec.step(np.zeros((2, 1)))
    with pytest.raises(ValueError, match="seed must be an int or 2 seeds"):
        vec.reset(seed=[1, 2, 3])
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 1\).*got shape \(2,\)"):
        vec.step(np.zeros(2))
    with pytest.raises(ValueError, match="and finite, got nan"):
        vec.step(np.array([[1.0], [np.nan]]))
    with pytest.raises(ValueError, match="unknown reset options"):
        vec.reset(options={"speed": 1.0})


def test_python_runs_while_the_batch_steps():
    """The batch step releases the GIL: while one step of two fine roads computes (about
    0.2 s here), the main thread counts; a step that kept the GIL would leave the count at 0."""
    import threading
    import time

    vec = bgym.make_vec(TRAFFIC, num_envs=2, cells=6000, T=0.25)
    vec.reset(seed=0)
    done = threading.Event()

    def work():
        vec.step(np.full((2, 1), Q_STAR))
        done.set()

    worker = threading.Thread(target=work)
    count = 0
    worker.start()
    time.sleep(0.02)  # let the worker enter the Rust call
    while not done.is_set():
        count += 1
    worker.join()
    assert count > 1000


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_vector_env_pickles_and_deep_copies_mid_run(case, how):
    """A copy taken mid-run (after autoresets, a partial reset and, for some cases, a plant
    that left its domain) goes on with the same bits as the original, the rngs included."""
    env_id, kwargs, k, steps, policy = CASES[case]
    vec = bgym.make_vec(env_id, num_envs=k, **kwargs)
    vec.reset(seed=[7 * i + 1 for i in range(k)])
    rng = np.random.default_rng(1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for step in range(steps // 2):
            vec.step(actions(policy, None, vec, rng, 1))
        vec.reset(seed=[None, 5] + [None] * (k - 2), options={"reset_mask": np.arange(k) == 1})
        for step in range(steps // 4):
            vec.step(actions(policy, None, vec, rng, 1))
        twin = pickle.loads(pickle.dumps(vec)) if how == "pickle" else copy.deepcopy(vec)
        assert type(twin) is type(vec) and twin.batch is not vec.batch
        for step in range(steps):
            act = actions(policy, None, vec, rng, step)
            if policy == "mixed" and step % 2 == 0:
                np.testing.assert_array_equal(twin.backstepping_action(), act)
            a, b = vec.step(act), twin.step(act)
            assert data_equivalence(a, b, exact=True), (case, how, step)
        assert data_equivalence(vec.reset(seed=3), twin.reset(seed=3), exact=True)


def test_the_channel_vector_env_is_registered_and_its_baselines_batched():
    vec = gymnasium.make_vec(CHANNEL, num_envs=3, vectorization_mode="vector_entry_point", cells=60, T=10.0)
    assert isinstance(vec.unwrapped, ChannelSaintVenantVectorEnv)
    obs, info = vec.reset(seed=0)
    assert obs.shape == (3, 102) and vec.observation_space.contains(obs)
    kwargs = dict(cells=60, random_amplitude=(0.05, 0.15), sensor_noise=0.02)
    v = bgym.make_vec(CHANNEL, num_envs=3, **kwargs)
    singles = [gymnasium.make(CHANNEL, **kwargs).unwrapped for _ in range(3)]
    v.reset(seed=[2, 7, 1])
    for e, s in zip(singles, [2, 7, 1]):
        e.reset(seed=s)
    for _ in range(5):
        for name in ("open_loop_action", "backstepping_action", "output_feedback_action"):
            np.testing.assert_array_equal(getattr(v, name)(), np.stack([getattr(e, name)() for e in singles]))
        act = v.open_loop_action() * 1.01
        _, _, _, _, info = v.step(act)
        assert (info["gate_discharge"] == act[:, 0]).all()
        for e, a in zip(singles, act):
            e.step(a)
