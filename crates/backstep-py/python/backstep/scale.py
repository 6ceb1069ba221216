"""More than one machine: data sets in shards, sweeps of runs and environment rollouts as Ray
tasks (``pip install "backstep-pde[ray]"``; the rest of backstep works without Ray).

* :func:`dataset` -- one Ray task per shard (one call of the Rust generator, GIL released),
  finished shards streamed to disk as they arrive, a failed shard retried, then merged: the
  file is byte for byte the one ``backstep dataset`` writes for the same seed, returned with
  its SHA-256.
* :func:`sweep` -- a list of runs (``simulate``'s keywords; :func:`grid` builds products of
  them) as Ray tasks, returned as a list of dicts (and a CSV): final norm, convergence time,
  guard fallbacks, m_hat(T).
* :func:`rollouts` -- episodes of a Gymnasium environment on Ray actors, each episode seeded
  by its index, so a rollout set is the same on any number of workers; a named baseline of a
  backstep environment runs in one batched vector environment per worker.

Every function checks its arguments in the caller, with the checks of the local path
(``backstep.dataset``, ``backstep.simulate`` and the environment's constructor), before any task
is sent; a failure inside a task raises the library's own exception (``ValueError``, ...), not
Ray's wrapper of it.

With no ``address`` a local Ray starts with the machine's cores (``workers`` to choose);
``address="auto"`` or ``"ray://host:10001"`` joins a cluster. On a cluster, config paths must
exist on every worker (or pass the config as a dict).

From the shell::

    python -m backstep.scale dataset --samples 2000 --n 50 --shards 8 --seed 0 --out kernels.safetensors
"""

import argparse
import csv
import hashlib
import itertools
import os
import shutil
import signal
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

#: Fault injection for the retry tests: a folder; every task kills its own worker process
#: (SIGKILL) the first time it runs, leaving a marker file there.
CRASH_ONCE = "BACKSTEP_SCALE_CRASH_ONCE"


def _ray():
    try:
        import ray
    except ImportError as e:
        raise ImportError('backstep.scale needs Ray: pip install "backstep-pde[ray]"') from e
    return ray


def init(address: Optional[str] = None, workers: Optional[int] = None):
    """Connect to Ray (``address``) or start a local Ray with ``workers`` CPUs (default: the
    machine's cores); a Ray already running in this process is used as it is."""
    ray = _ray()
    if not ray.is_initialized():
        options: Dict[str, Any] = dict(include_dashboard=False, log_to_driver=False)
        if address:
            ray.init(address=address, **options)
        else:
            ray.init(num_cpus=workers or os.cpu_count() or 1, **options)
    return ray


def sha256(path: Union[str, Path]) -> str:
    """The SHA-256 of a file, in hex."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _crash_once(tag: str) -> None:
    folder = os.environ.get(CRASH_ONCE)
    if folder:
        marker = Path(folder) / f"{tag}.crashed"
        if not marker.exists():
            marker.touch()
            os.kill(os.getpid(), signal.SIGKILL)


def _config(config: Any) -> Any:
    """Paths as absolute paths (the workers' working folder may differ)."""
    if isinstance(config, (str, os.PathLike)):
        return str(Path(config).resolve())
    return config


def _get(ray, ref: Any) -> Any:
    """``ray.get(ref)``, with an exception raised inside the task re-raised as itself."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as e:
        cause = getattr(e, "cause", None)
        if isinstance(cause, Exception):
            raise cause from None
        raise


def _get_all(ray, refs: Sequence[Any]) -> List[Any]:
    """Every result of ``refs``, in order; each one is fetched (so that Ray reports no
    unhandled error of another), then the first failure is raised as itself."""
    results, first = [], None
    for ref in refs:
        try:
            results.append(_get(ray, ref))
        except Exception as e:  # noqa: BLE001 - re-raised below
            first = first or e
    if first is not None:
        raise first
    return results


def _whole(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an integer >= {low}, got {value!r} ({type(value).__name__})")
    if value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value}")
    return value


def _shard_bytes(samples: int, n: int, seed: int, m_bar: float, config: Any, i: int, shards: int) -> bytes:
    """Shard i of `shards`, generated on the worker, returned as the file's bytes."""
    _crash_once(f"shard-{i}")
    import backstep

    with tempfile.TemporaryDirectory(prefix="backstep-shard-") as tmp:
        path = Path(tmp) / "shard.safetensors"
        backstep.dataset(samples=samples, n=n, seed=seed, m_bar=m_bar, config=config, shard=f"{i}/{shards}", out=str(path))
        return path.read_bytes()


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def dataset(
    samples: int = 2000,
    n: int = 50,
    shards: Optional[int] = None,
    seed: int = 0,
    m_bar: float = 4.0,
    config: Any = None,
    out: Union[str, Path] = "dataset.safetensors",
    address: Optional[str] = None,
    workers: Optional[int] = None,
    retries: int = 3,
    keep_shards: bool = False,
    progress: Optional[Callable[[int, int], None]] = None,
) -> Tuple[Path, str]:
    """The data set of ``backstep dataset --samples S --n N --seed SEED --m-bar M [--config
    C]`` made as ``shards`` Ray tasks (default: one per CPU of the cluster), each retried up to
    ``retries`` times when it fails or its worker dies. Finished shards are written to
    ``OUT.shards/`` as they arrive (kept with ``keep_shards``), then merged into ``out``.
    ``progress(done, shards)`` is called after each shard. Returns ``(out, sha256)``. A shard
    whose input is refused raises that error (``ValueError``), unretried."""
    import backstep

    samples = _whole("samples", samples, 1)
    if shards is not None:
        shards = min(_whole("shards", shards, 1), samples)
    retries = _whole("retries", retries, 0)
    config = _config(config)

    def check(shards: int) -> None:
        # The local path's checks (the memory one per shard included), before any task.
        backstep.dataset(samples=samples, n=n, seed=seed, m_bar=m_bar, config=config, shard=f"0/{shards}", dry_run=True)

    if shards is not None:
        check(shards)
    ray = init(address, workers)
    if shards is None:
        shards = min(max(1, int(ray.cluster_resources().get("CPU", 1))), samples)
        check(shards)
    out = Path(out)
    folder = out.with_name(out.name + ".shards")
    folder.mkdir(parents=True, exist_ok=True)
    # Worker deaths are retried; errors of the input (the generator's ValueError) are not.
    task = ray.remote(max_retries=retries)(_shard_bytes)
    pending = {task.remote(samples, n, seed, m_bar, config, i, shards): i for i in range(shards)}
    files: List[Path] = []
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                i = pending.pop(ref)
                path = folder / f"shard-{i:05d}-of-{shards:05d}.safetensors"
                _write_atomic(path, _get(ray, ref))
                files.append(path)
                if progress:
                    progress(len(files), shards)
    except BaseException:
        for ref in pending:
            ray.cancel(ref)
        if not keep_shards:
            shutil.rmtree(folder, ignore_errors=True)
        raise
    backstep.merge_datasets([str(f) for f in sorted(files)], out=str(out))
    if not keep_shards:
        shutil.rmtree(folder)
    return out, sha256(out)


def grid(**axes: Union[Sequence[Any], Any]) -> List[Dict[str, Any]]:
    """The product of the given values: ``grid(controller=["adaptive", "exact"], seed=[0, 1])``
    is four runs. A value that is not a list or tuple is the same in every run."""
    keys = list(axes)
    values = [v if isinstance(v, (list, tuple)) else [v] for v in axes.values()]
    return [dict(zip(keys, combo)) for combo in itertools.product(*values)]


def convergence_time(t: Sequence[float], norm: Sequence[float], fraction: float = 1e-3) -> Optional[float]:
    """The first time from which ‖ψ‖ + ‖φ‖ stays below ``fraction`` of its initial value (None
    if it never does)."""
    if len(norm) == 0:
        return None
    bound = fraction * norm[0]
    above = [k for k, v in enumerate(norm) if not v <= bound]
    if not above:
        return float(t[0])
    k = above[-1] + 1
    return float(t[k]) if k < len(t) else None


def _run(description: Mapping[str, Any]) -> Dict[str, Any]:
    import backstep

    _crash_once("run-" + hashlib.sha256(repr(sorted(description.items())).encode()).hexdigest()[:16])
    run = dict(description)
    controller = run.pop("controller", "adaptive")
    config = _config(run.pop("config", None))
    row: Dict[str, Any] = {"controller": controller, **{k: v for k, v in description.items() if k != "controller"}}
    try:
        r = backstep.simulate(controller, config, snapshots=0, **run)
        diverged = None
    except backstep.DivergedError as e:
        r = e.args[1]
        diverged = str(e.args[0])
    row["diverged"] = diverged is not None
    row["final_norm"] = float(r["final_norm"]) if diverged is None else float("nan")
    row["convergence_time"] = convergence_time(r["t"], r["norm"]) if diverged is None else None
    guard = r.get("guard")
    row["fallbacks"] = int(guard["fallbacks"]) if guard else 0
    m_hat = r.get("m_hat_final")
    for i in range(4):
        row[f"m_hat_{i + 1}"] = float(m_hat[i]) if m_hat is not None else None
    row["run_seconds"] = float(r["run_seconds"])
    if diverged is not None:
        row["reason"] = diverged
    return row


def sweep(
    runs: Iterable[Mapping[str, Any]],
    out: Optional[Union[str, Path]] = None,
    address: Optional[str] = None,
    workers: Optional[int] = None,
    retries: int = 3,
    progress: Optional[Callable[[int, int], None]] = None,
) -> List[Dict[str, Any]]:
    """Each run (a dict of ``controller``, ``config`` and :func:`backstep.simulate`'s keywords)
    as a Ray task; returns, in the order of ``runs``, one dict per run: its description,
    ``diverged``, ``final_norm``, ``convergence_time`` (norm below 10⁻³ of its start for good),
    ``fallbacks`` (guarded neural runs), ``m_hat_1..4`` (m_hat(T) of adaptive runs) and
    ``run_seconds``; written to ``out`` as CSV when given."""
    import backstep

    runs = [dict(r) for r in runs]
    retries = _whole("retries", retries, 0)

    def check(run: Dict[str, Any]) -> Optional[BaseException]:
        # The local path's checks of one run (simulate's dry run, GIL released).
        run = dict(run)
        controller = run.pop("controller", "adaptive")
        try:
            backstep.simulate(controller, _config(run.pop("config", None)), snapshots=0, dry_run=True, **run)
        except (TypeError, ValueError, OSError) as e:
            return e
        return None

    # Every run checked before any task, on the caller's threads; the first bad run is named.
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        for k, e in enumerate(pool.map(check, runs)):
            if e is not None:
                raise type(e)(f"run {k}: {e}") from None
    ray = init(address, workers)
    task = ray.remote(max_retries=retries)(_run)
    refs = [task.remote(r) for r in runs]
    rows: List[Optional[Dict[str, Any]]] = [None] * len(refs)
    index = {ref: k for k, ref in enumerate(refs)}
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=min(len(pending), 16), timeout=1.0)
        for ref in ready:
            rows[index[ref]] = _get(ray, ref)
        if progress and ready:
            progress(sum(r is not None for r in rows), len(rows))
    result = [r for r in rows if r is not None]
    if out is not None:
        write_csv(result, out)
    return result


def write_csv(rows: Sequence[Mapping[str, Any]], out: Union[str, Path]) -> None:
    """Rows of dicts as CSV (the union of their keys, in order of appearance), atomically."""
    keys: List[str] = []
    for r in rows:
        keys.extend(k for k in r if k not in keys)
    out = Path(out)
    tmp = out.with_name(f".{out.name}.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in keys})
    os.replace(tmp, out)


class _Roller:
    """One worker's environments: a single one for function policies, and for a named
    baseline of a backstep environment one native vector environment per batch size, whose
    batched baseline and step advance all its sub-environments in one call."""

    def __init__(self, env_id: str, env_kwargs: Mapping[str, Any]):
        import gymnasium

        import backstep.gym  # noqa: F401 (registers the environments)

        self.env_id, self.env_kwargs = env_id, dict(env_kwargs)
        self.env = gymnasium.make(env_id, **env_kwargs)
        self.vectors: Dict[int, Any] = {}

    def episode(self, seed: int, policy: Union[str, Callable[[Any, Any], Any]]) -> Dict[str, Any]:
        env = self.env
        obs, _ = env.reset(seed=seed)
        total, steps, done = 0.0, 0, False
        while not done:
            action = getattr(env.unwrapped, policy)() if isinstance(policy, str) else policy(env.unwrapped, obs)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            steps += 1
            done = terminated or truncated
        return {"seed": seed, "return": total, "steps": steps}

    def batch(self, seeds: Sequence[int], policy: str) -> List[Dict[str, Any]]:
        """The episodes of ``seeds`` in one vector environment of K = len(seeds), sub-environment
        i reset with seeds[i]: each the same bits as :meth:`episode` (the rewards summed in the
        same order); a sub-environment whose episode has ended runs on (autoreset) unused until
        the last one ends."""
        import numpy as np

        from backstep import vector

        k = len(seeds)
        if k not in self.vectors:
            self.vectors[k] = vector.make_vec(self.env_id, num_envs=k, copy=False, **self.env_kwargs)
        envs = self.vectors[k]
        envs.reset(seed=[int(s) for s in seeds])
        totals = [0.0] * k
        steps = np.zeros(k, dtype=np.int64)
        running = np.ones(k, dtype=np.bool_)
        while running.any():
            _, reward, terminated, truncated, _ = envs.step(getattr(envs, policy)())
            for i in np.flatnonzero(running):
                totals[i] += float(reward[i])
            steps[running] += 1
            running &= ~(terminated | truncated)
        return [{"seed": int(s), "return": totals[i], "steps": int(steps[i])} for i, s in enumerate(seeds)]


def _batched(env_id: str, policy: Any) -> bool:
    """Whether the episodes run in native vector environments: a named baseline of a backstep
    environment that its vector environment computes for all sub-environments at once."""
    if not isinstance(policy, str):
        return False
    from backstep import vector

    return env_id in vector.VECTOR_ENVS and callable(getattr(vector.VECTOR_ENVS[env_id], policy, None))


def rollouts(
    env_id: str,
    policy: Union[str, Callable[[Any, Any], Any]],
    episodes: int,
    seed: int = 0,
    env_kwargs: Optional[Mapping[str, Any]] = None,
    address: Optional[str] = None,
    workers: Optional[int] = None,
    num_envs: Optional[int] = None,
) -> List[Dict[str, Any]]:
    """``episodes`` episodes of ``env_id`` on ``workers`` Ray actors (default: the cluster's
    CPUs), episode k reset with seed ``seed + k``: the same list on any number of workers.
    ``policy`` is the name of a method of the environment giving the action (a baseline such as
    ``"backstepping_action"``) or a function ``policy(env, obs)``. Returns ``seed``, ``return``
    and ``steps`` per episode, in order.

    A named baseline of a backstep environment runs in one native vector environment per
    worker (:mod:`backstep.vector`): each worker takes a contiguous share of the episodes and
    steps them ``num_envs`` at a time (default: its whole share, at most 64), the baseline and
    the step batched in Rust; each episode is the same bits as in a single environment. A
    function policy runs episode by episode in a single environment per worker.

    The episodes differ only as far as the environment draws from its seed: pass ``env_kwargs``
    that make it random (``{"random_amplitude": (0.05, 0.15)}`` for the traffic road, whose
    default initial wave is the same every time)."""
    episodes = _whole("episodes", episodes, 0)
    seed = _whole("seed", seed, 0)
    if workers is not None:
        workers = _whole("workers", workers, 1)
    if num_envs is not None:
        num_envs = _whole("num_envs", num_envs, 1)
    env_kwargs = dict(env_kwargs or {})
    _check_rollout(env_id, policy, env_kwargs)
    ray = init(address, workers)
    count = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
    actor = ray.remote(_Roller)
    actors = [actor.remote(env_id, env_kwargs) for _ in range(min(count, max(episodes, 1)))]
    if not _batched(env_id, policy):
        refs = [actors[k % len(actors)].episode.remote(seed + k, policy) for k in range(episodes)]
        return _get_all(ray, refs)
    share = -(-episodes // len(actors)) if episodes else 0
    size = min(num_envs or share, share, MAX_NUM_ENVS) if share else 0
    refs = []
    for w, a in enumerate(actors):
        mine = list(range(seed + w * share, seed + min((w + 1) * share, episodes)))
        refs += [a.batch.remote(mine[j:j + size], policy) for j in range(0, len(mine), size)]
    return [row for rows in _get_all(ray, refs) for row in rows]


#: The most sub-environments of one worker's vector environment in :func:`rollouts`.
MAX_NUM_ENVS = 64


def _check_rollout(env_id: str, policy: Any, env_kwargs: Mapping[str, Any]) -> None:
    """The environment made here as each actor makes it, and the policy one of its methods
    giving the action or a function ``policy(env, obs)``."""
    import gymnasium

    import backstep.gym  # noqa: F401 (registers the environments)

    env = gymnasium.make(env_id, **env_kwargs)
    try:
        baselines = sorted(m for m in dir(env.unwrapped) if m.endswith("_action") and callable(getattr(env.unwrapped, m)))
        if isinstance(policy, str):
            if policy not in baselines:
                raise ValueError(
                    f"policy {policy!r} is not a baseline of {type(env.unwrapped).__name__}: use one of "
                    f"{', '.join(baselines) or '(none)'}, or a function policy(env, obs)"
                )
        elif not callable(policy):
            raise TypeError(f"policy must be the name of a baseline or a function policy(env, obs), got {policy!r}")
    finally:
        env.close()


def _main(argv: Optional[Sequence[str]] = None) -> None:
    p = argparse.ArgumentParser(prog="python -m backstep.scale", description="backstep on Ray")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("dataset", help="a data set in shards on Ray, merged (as backstep dataset)")
    d.add_argument("--samples", type=int, default=2000)
    d.add_argument("--n", type=int, default=50)
    d.add_argument("--shards", type=int, default=None, help="default: one per CPU")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--m-bar", type=float, default=4.0)
    d.add_argument("--config", default=None)
    d.add_argument("--out", required=True)
    d.add_argument("--address", default=None, help="a Ray cluster (default: a local Ray)")
    d.add_argument("--workers", type=int, default=None, help="CPUs of the local Ray")
    d.add_argument("--keep-shards", action="store_true")
    args = p.parse_args(argv)
    try:
        out, digest = _dataset_from(args)
    except Exception as e:  # one readable line, as the command line prints
        cause = getattr(e, "cause", None) or e
        raise SystemExit(f"error: {str(cause).splitlines()[0] if str(cause) else type(cause).__name__}") from None
    print(f"wrote {out}  sha256 {digest}")


def _dataset_from(args: argparse.Namespace) -> Tuple[Path, str]:
    return dataset(
        samples=args.samples, n=args.n, shards=args.shards, seed=args.seed, m_bar=args.m_bar,
        config=args.config, out=args.out, address=args.address, workers=args.workers,
        keep_shards=args.keep_shards,
        progress=lambda k, total: print(f"shard {k}/{total} done", flush=True),
    )


if __name__ == "__main__":
    _main()
