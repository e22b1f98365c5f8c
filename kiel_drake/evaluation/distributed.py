"""Trials on Ray: a local Ray on this machine (``--workers K``) or a cluster (``--ray ADDR``).

The knowledge is put into Ray's object store once; each worker is an actor that builds the
behaviour's closed loop once (``Evaluation.make_runner``) and runs trial after trial by
resetting its Context. The scenario travels as YAML text (:mod:`.shipping`); workers import
``kiel_drake`` themselves (installed on every node: see the README). Results come back as
they finish; a worker that dies mid-trial is replaced and its trial retried once on another
worker, and marked if it fails again.
"""

from __future__ import annotations

import os
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from kiel_drake.behaviors.description import Behaviour
from kiel_drake.evaluation.shipping import ShippedScenario

__all__ = ["RayError", "check_ray_address", "start_ray", "stop_ray", "ray_map", "run_trials",
           "worker_memory_mb"]

#: How long to wait for a cluster to answer before giving up (s).
CONNECT_TIMEOUT = 25.0


class RayError(ValueError):
    """Ray could not be started or reached."""


def check_ray_address(address: str, timeout: float = 5.0) -> tuple[str, int]:
    """``host:port`` of a Ray head that accepts a TCP connection; :class:`RayError` if not."""
    text = address.strip()
    if text.startswith("ray://"):
        text = text[len("ray://"):]
    host, sep, port_text = text.rpartition(":")
    if not sep or not host or not port_text.isdigit():
        raise RayError(f"--ray {address}: expected HOST:PORT, e.g. 127.0.0.1:6379")
    port = int(port_text)
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as err:
        raise RayError(f"--ray {address}: cannot reach a Ray head there "
                       f"({err.strerror or err})") from None
    return host, port


def start_ray(*, workers: int | None = None, address: str | None = None) -> bool:
    """Start a local Ray with ``workers`` CPUs, or join the cluster at ``address``.

    Returns whether this call started (and so must stop) Ray. Raises :class:`RayError`
    within :data:`CONNECT_TIMEOUT` seconds when the cluster does not answer.
    """
    import ray

    if ray.is_initialized():
        return False
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                              "logging_level": "error", "configure_logging": True}
    if address is not None:
        check_ray_address(address)
        kwargs["address"] = address
    else:
        if workers is None or workers < 1:
            raise RayError(f"--workers must be at least 1, got {workers}")
        kwargs["num_cpus"] = int(workers)
        kwargs["address"] = "local"
        kwargs["_node_ip_address"] = "127.0.0.1"  # a local Ray stays on loopback
    # ray.init must run in the main thread (started from another thread, the local Ray
    # dies soon after); a cluster that accepts TCP but never answers is cut off by an alarm.
    use_alarm = address is not None and threading.current_thread() is threading.main_thread()

    def give_up(signum, frame):
        raise TimeoutError(f"Ray did not answer within {CONNECT_TIMEOUT:.0f} s")

    previous = signal.signal(signal.SIGALRM, give_up) if use_alarm else None
    if use_alarm:
        signal.alarm(int(CONNECT_TIMEOUT))
    try:
        ray.init(**kwargs)
    except BaseException as err:
        if isinstance(err, KeyboardInterrupt):
            raise
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise RayError(f"Ray could not start{' at ' + address if address else ''}: "
                       f"{first}") from None
    finally:
        if use_alarm:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, previous)
    return True


def stop_ray() -> None:
    import ray

    if ray.is_initialized():
        ray.shutdown()


def _cluster_cpus() -> int:
    import ray

    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def ray_map(function: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
    """``[function(x) for x in items]`` as Ray tasks, results in order (for independent
    fits: the same result as the serial map)."""
    import ray

    remote = ray.remote(num_cpus=1)(function)
    return ray.get([remote.remote(x) for x in items])


class _TrialWorker:
    """One Ray actor: builds the behaviour's loop once, then runs trials."""

    def __init__(self, behaviour: Behaviour, shipped: ShippedScenario, knowledge: Any,
                 options: dict[str, Any]) -> None:
        from kiel_drake.evaluation.shipping import unship

        spec = behaviour.evaluation
        assert spec is not None
        self._runner = spec.make_runner(unship(shipped), knowledge, **options)
        self._name = f"{socket.gethostname()}:{os.getpid()}"

    def run(self, seed: int) -> dict[str, Any]:
        start = time.perf_counter()
        row = {"seed": int(seed), **self._runner.run_trial(int(seed))}
        row["trial_s"] = time.perf_counter() - start
        row["worker"] = self._name
        row["worker_mb"] = self.memory_mb()
        return row

    def memory_mb(self) -> float:
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_trials(behaviour: Behaviour, shipped: ShippedScenario, knowledge: Any, seeds: Sequence[int],
               options: dict[str, Any], *, workers: int | None = None
               ) -> Iterator[dict[str, Any]]:
    """Yield trial rows as they finish (any order), ``workers`` actors at a time (default:
    the cluster's CPUs). Ray must be started (:func:`start_ray`)."""
    import ray
    from ray.exceptions import RayActorError, WorkerCrashedError

    worker_class = ray.remote(num_cpus=1, max_restarts=0)(_TrialWorker)
    knowledge_ref = ray.put(knowledge)
    count = min(len(seeds), workers or _cluster_cpus())
    if count == 0:
        return

    def new_actor():
        return worker_class.remote(behaviour, shipped, knowledge_ref, options)

    actors = [new_actor() for _ in range(count)]
    queue: list[tuple[int, int]] = [(int(s), 0) for s in seeds]  # (seed, attempt)
    running: dict[Any, tuple[int, int, int]] = {}  # future -> (actor index, seed, attempt)

    def submit(index: int) -> None:
        seed, attempt = queue.pop(0)
        running[actors[index].run.remote(seed)] = (index, seed, attempt)

    try:
        for index in range(count):
            if queue:
                submit(index)
        while running:
            done, _ = ray.wait(list(running), num_returns=1)
            future = done[0]
            index, seed, attempt = running.pop(future)
            try:
                row = ray.get(future)
            except (RayActorError, WorkerCrashedError) as err:
                actors[index] = new_actor()
                if attempt == 0:
                    queue.insert(0, (seed, 1))
                else:
                    row = {"seed": seed, "success": False, "worker": "died",
                           "reason": f"the worker died twice on this trial ({type(err).__name__})",
                           "retried": True}
                    yield row
            else:
                if attempt:
                    row["retried"] = True
                yield row
            if queue:
                submit(index)
    finally:
        for actor in actors:
            try:
                ray.kill(actor)
            except Exception:
                pass


def worker_memory_mb(behaviour: Behaviour, shipped: ShippedScenario, knowledge: Any,
                     options: dict[str, Any]) -> float:
    """Peak memory of one worker that built the loop (MB), for the scaling benchmark."""
    import ray

    actor = ray.remote(num_cpus=1)(_TrialWorker).remote(behaviour, shipped, knowledge, options)
    try:
        return float(ray.get(actor.memory_mb.remote()))
    finally:
        ray.kill(actor)
