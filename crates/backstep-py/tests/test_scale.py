"""Scale-out: data sets on a local Ray equal the unsharded file byte for byte, also when every
shard's worker is killed once; sweeps and rollouts return the same rows on 1 and 2 workers;
the Gymnasium vector environments are seeded; the Slurm recipe's steps, run locally, merge
to the unsharded file."""

import hashlib
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import backstep
from conftest import ROOT, cli_binary


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def unsharded(tmp_path, samples, n, seed):
    path = tmp_path / "whole.safetensors"
    backstep.dataset(samples=samples, n=n, seed=seed, out=str(path))
    return sha(path)


def test_the_slurm_recipe_run_locally_merges_to_the_unsharded_file(tmp_path):
    binary = cli_binary()
    if binary is None:
        pytest.skip("the backstep binary is not built")
    out = tmp_path / "slurm.safetensors"
    env = dict(os.environ, SHARDS="3", OUT=str(out), SAMPLES="30", N="16", SEED="7", BACKSTEP=binary)
    for i in range(3):  # what the array job runs, one task id after the other
        subprocess.run(["bash", ROOT / "scripts/slurm/dataset-shard.sbatch"], env=dict(env, SLURM_ARRAY_TASK_ID=str(i)), check=True, capture_output=True)
    merged = subprocess.run(["bash", ROOT / "scripts/slurm/merge.sbatch"], env=env, check=True, capture_output=True, text=True)
    assert sha(out) in merged.stdout
    assert sha(out) == unsharded(tmp_path, 30, 16, 7)
    # A missing shard stops the merge with a message.
    (out.parent / (out.name + ".shards") / "shard-00001.safetensors").unlink()
    failed = subprocess.run(["bash", ROOT / "scripts/slurm/merge.sbatch"], env=env, capture_output=True, text=True)
    assert failed.returncode != 0 and "missing shard" in failed.stderr


gymnasium = pytest.importorskip("gymnasium")


def test_vector_environments_are_seeded():
    from backstep.gym import HyperbolicEnv
    from backstep.traffic import TrafficARZEnv

    for make, kwargs in ((HyperbolicEnv, {"n": 20, "T": 0.5}), (TrafficARZEnv, {"T": 2.0, "random_amplitude": (0.05, 0.15)})):
        fns = [lambda: make(**kwargs) for _ in range(2)]
        # Workers spawned, not forked: by now this process runs rayon's threads, and a fork of a
        # threaded process may leave a worker dead on arrival.
        asynchronous = gymnasium.vector.AsyncVectorEnv(fns, context="spawn")
        for vector in (gymnasium.vector.SyncVectorEnv(fns), asynchronous):
            a, _ = vector.reset(seed=11)
            b, _ = vector.reset(seed=11)
            assert np.array_equal(a, b)
            assert not np.array_equal(a[0], a[1]) or make is HyperbolicEnv  # seeds 11 and 12
            obs, reward, term, trunc, _ = vector.step(vector.action_space.sample() * 0 + vector.single_action_space.low)
            assert obs.shape == a.shape and reward.shape == (2,)
            vector.close()


ray = pytest.importorskip("ray")
scale = pytest.importorskip("backstep.scale")


@pytest.fixture
def local_ray():
    def start(env=None):
        ray.shutdown()
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": env or {}})
        return ray

    yield start
    ray.shutdown()


def test_a_two_worker_data_set_is_the_unsharded_file_byte_for_byte(tmp_path, local_ray):
    local_ray()
    seen = []
    out, digest = scale.dataset(samples=40, n=20, shards=4, seed=3, out=tmp_path / "ray.safetensors", progress=lambda k, s: seen.append((k, s)))
    assert digest == sha(out) == unsharded(tmp_path, 40, 20, 3)
    assert seen[-1] == (4, 4) and not (tmp_path / "ray.safetensors.shards").exists()


def test_a_worker_killed_mid_shard_is_rerun_with_the_same_result(tmp_path, local_ray):
    crashes = tmp_path / "crashes"
    crashes.mkdir()
    local_ray({scale.CRASH_ONCE: str(crashes)})
    out, digest = scale.dataset(samples=30, n=16, shards=3, seed=5, out=tmp_path / "killed.safetensors")
    # Every shard's first worker was killed (SIGKILL) and the shard ran again.
    assert sorted(p.name for p in crashes.iterdir()) == [f"shard-{i}.crashed" for i in range(3)]
    assert digest == unsharded(tmp_path, 30, 16, 5)


def test_sweeps_return_one_row_per_run_in_order(tmp_path, local_ray):
    local_ray()
    runs = scale.grid(controller=["exact", "adaptive"], t_final=[1.0, 2.0], n=20)
    rows = scale.sweep(runs, out=tmp_path / "sweep.csv")
    assert [(r["controller"], r["t_final"]) for r in rows] == [(r["controller"], r["t_final"]) for r in runs]
    for r in rows:
        assert not r["diverged"] and r["final_norm"] > 0
        assert (r["m_hat_1"] is None) == (r["controller"] == "exact")
    direct = backstep.simulate("adaptive", n=20, t_final=2.0)
    assert rows[3]["final_norm"] == direct["final_norm"]
    text = (tmp_path / "sweep.csv").read_text().splitlines()
    assert text[0].startswith("controller,t_final,n,diverged,final_norm,convergence_time") and len(text) == 5
    # A run that diverges is a row, not an error.
    bad = scale.sweep([{"controller": "open-loop", "m": [30.0, 30.0, 30.0, 30.0], "t_final": 5.0, "n": 20}])
    assert bad[0]["diverged"] and "reason" in bad[0]


def test_rollouts_are_the_same_on_one_and_two_workers(local_ray):
    local_ray()
    kwargs = {"T": 5.0, "random_amplitude": (0.05, 0.15)}
    one = scale.rollouts("backstep/TrafficARZ-v0", "backstepping_action", episodes=4, seed=20, env_kwargs=kwargs, workers=1)
    two = scale.rollouts("backstep/TrafficARZ-v0", "backstepping_action", episodes=4, seed=20, env_kwargs=kwargs, workers=2)
    assert one == two and [e["seed"] for e in one] == [20, 21, 22, 23]
    assert all(e["steps"] == 20 for e in one)


@pytest.mark.parametrize(
    "call, kind, needle",
    [
        (lambda out: scale.dataset(samples=10, n=1, shards=2, out=out), ValueError, "invalid grid size n = 1: need at least 2 intervals"),
        (lambda out: scale.dataset(samples=10**9, shards=2, out=out), ValueError, "samples at N = 50 need"),
        (lambda out: scale.dataset(samples=0, out=out), ValueError, "samples must be an integer >= 1, got 0"),
        (lambda out: scale.dataset(samples=10, shards=2.5, out=out), TypeError, "shards must be an integer >= 1, got 2.5"),
        (lambda out: scale.dataset(samples=10, shards=2, seed=-1, out=out), ValueError, "seed must be an integer with 0 ≤ seed < 2**64, got -1"),
        (lambda out: scale.sweep([{"controller": "exact"}, {"controller": "bogus"}]), ValueError, 'run 1: unknown controller "bogus"'),
        (lambda out: scale.sweep([{"controller": "exact", "n": 1}]), ValueError, "run 0: invalid grid size n = 1"),
        (lambda out: scale.sweep([{"controller": "exact", "tfinal": 1.0}]), TypeError, "run 0: "),
        (lambda out: scale.rollouts("backstep/TrafficARZ-v0", "fly", episodes=2), ValueError,
         "policy 'fly' is not a baseline of TrafficARZEnv: use one of backstepping_action, open_loop_action, output_feedback_action"),
        (lambda out: scale.rollouts("backstep/TrafficARZ-v0", 3, episodes=2), TypeError, "policy must be the name of a baseline or a function"),
        (lambda out: scale.rollouts("backstep/TrafficARZ-v0", "open_loop_action", episodes=2, env_kwargs={"nodes": 5.5}), TypeError,
         "nodes must be an integer >= 5, got 5.5"),
        (lambda out: scale.rollouts("backstep/TrafficARZ-v0", "open_loop_action", episodes=-1), ValueError, "episodes must be an integer >= 0, got -1"),
    ],
)
def test_bad_input_is_refused_in_the_caller_before_ray_starts(call, kind, needle, tmp_path):
    ray.shutdown()
    with pytest.raises(kind) as info:
        call(tmp_path / "d.safetensors")
    assert needle in str(info.value) and "ray::" not in str(info.value) and "\x1b[" not in str(info.value)
    assert not ray.is_initialized()


def test_a_failure_inside_a_task_is_the_librarys_own_exception(local_ray, capfd):
    local_ray()
    with pytest.raises(ValueError) as info:
        scale.rollouts("backstep/TrafficARZ-v0", lambda env, obs: np.zeros(5), episodes=3, env_kwargs={"T": 1.0}, workers=2)
    assert type(info.value) is ValueError
    assert str(info.value).startswith("the action must be an array of shape (1,)"), str(info.value)
    ray.shutdown()
    assert "Unhandled error" not in capfd.readouterr().err
