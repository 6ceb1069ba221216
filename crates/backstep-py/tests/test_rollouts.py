"""backstep.scale.rollouts in native vector environments: a worker's batch of episodes equals
the same episodes one by one in a single environment (no Ray needed for that), and on Ray the
batched rollouts equal the episode-by-episode ones on 1 and 2 workers and for any batch size."""

import pytest

pytest.importorskip("gymnasium")
from backstep import scale  # noqa: E402

TRAFFIC = "backstep/TrafficARZ-v0"
CHANNEL = "backstep/ChannelSaintVenant-v0"
CASES = [
    (TRAFFIC, {"T": 10.0, "cells": 60, "random_amplitude": (0.05, 0.15)}, "backstepping_action"),
    (CHANNEL, {"T": 5.0, "cells": 60, "random_amplitude": (-0.1, 0.1)}, "output_feedback_action"),
]


@pytest.mark.parametrize("env_id, kwargs, policy", CASES)
def test_a_batch_of_episodes_equals_them_one_by_one(env_id, kwargs, policy):
    roller = scale._Roller(env_id, kwargs)
    seeds = [4, 0, 17, 9, 2]
    batch = roller.batch(seeds, policy)
    assert batch == [roller.episode(s, policy) for s in seeds]
    assert len({row["return"] for row in batch}) == len(seeds)  # the seeds drew different waves


def test_the_batched_path_is_taken_for_named_baselines_of_backstep_environments():
    assert scale._batched(TRAFFIC, "backstepping_action") and scale._batched(CHANNEL, "open_loop_action")
    assert scale._batched("backstep/Hyperbolic2x2-v0", "backstepping_action")
    assert not scale._batched(TRAFFIC, lambda env, obs: env.open_loop_action())
    assert not scale._batched("CartPole-v1", "backstepping_action")


ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def local_ray():
    ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.mark.parametrize("env_id, kwargs, policy", CASES)
def test_batched_rollouts_equal_the_episode_by_episode_ones_on_one_and_two_workers(local_ray, env_id, kwargs, policy):
    def one_by_one(env, obs):
        return getattr(env, policy)()

    reference = scale.rollouts(env_id, one_by_one, episodes=7, seed=30, env_kwargs=kwargs, workers=1)
    assert [row["seed"] for row in reference] == list(range(30, 37))
    for workers, num_envs in ((1, None), (2, None), (2, 2)):
        rows = scale.rollouts(env_id, policy, episodes=7, seed=30, env_kwargs=kwargs, workers=workers, num_envs=num_envs)
        assert rows == reference, (workers, num_envs)


def test_num_envs_is_checked_before_ray_starts():
    ray.shutdown()
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1, got 0"):
        scale.rollouts(TRAFFIC, "open_loop_action", episodes=2, num_envs=0)
    assert not ray.is_initialized()
