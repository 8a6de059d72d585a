"""What reaches a learner process: the pickled env and model (a payload file), and the replica built from it."""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import io
import os
import tempfile
from typing import Any

import cloudpickle
import torch as th
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import VecEnvWrapper

from sb3_noisy_a3c.parallel.common import SEED_STRIDE
from sb3_noisy_a3c.parallel.processes import set_worker_threads
from sb3_noisy_a3c.parallel.protocol import ParallelAlgorithm


def _rebuild_wrapper(cls: type[VecEnvWrapper], state: dict[str, Any]) -> VecEnvWrapper:
    """A VecEnv wrapper from its attributes, less the class members that SB3 caches on it."""
    wrapper = cls.__new__(cls)
    wrapper.__dict__.update(state)
    wrapper.class_attributes = dict(inspect.getmembers(cls))
    return wrapper


class _EnvPickler(cloudpickle.CloudPickler):
    """cloudpickle, plus SB3's VecEnv wrappers: they cache their class's members (an ABC's, which do
    not pickle), and VecNormalize pickles itself without the VecEnv it wraps (SB3 saves only its statistics)."""

    def reducer_override(self, obj: Any) -> Any:
        if isinstance(obj, VecEnvWrapper):
            state = {k: v for k, v in obj.__dict__.items() if k != "class_attributes"}
            return _rebuild_wrapper, (type(obj), state)
        return super().reducer_override(obj)


def dumps_env(env: Any) -> bytes:
    """
    A VecEnv as bytes, wrappers included (see :class:`_EnvPickler`).

    :param env: The VecEnv
    """
    buffer = io.BytesIO()
    _EnvPickler(buffer).dump(env)
    return buffer.getvalue()


def pickle_env(env: Any) -> bytes:
    """
    The training environment as bytes for the worker processes, or a ValueError before any starts.

    :param env: The model's VecEnv
    """
    try:
        return dumps_env(env)
    except Exception as exc:
        raise ValueError(
            f"The environment cannot be pickled to a worker process ({type(exc).__name__}: {exc}). "
            "With n_workers > 1, pass an env id, a DummyVecEnv of picklable environments (make_vec_env), "
            "or a VecEnv wrapper around one; SubprocVecEnv cannot be sent to workers."
        ) from None


def model_bytes(model: ParallelAlgorithm) -> bytes:
    """
    The model (weights, optimizer state, counters) as SB3 saves it, for building replicas.

    :param model: The model to copy
    """
    buffer = io.BytesIO()
    model.save(buffer)
    return buffer.getvalue()


def weights_checksum(policy: th.nn.Module) -> str:
    """
    SHA-256 of the policy's parameters and non-noise buffers, to check that replicas are identical.

    :param policy: The policy
    """
    digest = hashlib.sha256()
    for name, tensor in policy.state_dict().items():
        if not name.endswith("_epsilon"):  # every learner draws its own noise
            digest.update(name.encode())
            digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def write_payload(job: dict[str, Any]) -> str:
    """
    Write what the workers need to start (the algorithm's class, the model, the env) to a private file.

    The payload does not travel in the spawned process's arguments: those are written into the
    child's pipe by ``Process.start()``, which blocks for ever once the pipe is full if the child
    dies before reading it (the parent itself holds the pipe's read end until the write ends). A file
    is never a wait: a child that dies before reading it is simply seen dead.

    :param job: The payload; ``job["algorithm"]`` is the model's class (cloudpickle sends a class of
        an importable module by reference and one of ``__main__`` by value)
    :return: The file's path; the caller deletes it (:func:`remove_payload`)
    """
    fd, path = tempfile.mkstemp(prefix="noisy-a3c-", suffix=".payload")  # mode 0600
    with os.fdopen(fd, "wb") as file:
        cloudpickle.dump(job, file)
    return path


def read_payload(path: str) -> dict[str, Any]:
    """
    A worker's start-up payload, written by :func:`write_payload`.

    :param path: The file's path
    """
    with open(path, "rb") as file:
        job: dict[str, Any] = cloudpickle.load(file)
    return job


def remove_payload(path: str | None) -> None:
    """
    Delete a payload file (once every worker has started or stopped).

    :param path: The file's path, or None
    """
    if path is not None:
        with contextlib.suppress(OSError):
            os.unlink(path)


def build_replica(job: dict[str, Any], rank: int, device: str) -> ParallelAlgorithm:
    """
    A learner's replica, in a worker process: the model from ``job["model"]``, rebuilt with the
    caller's class (``job["algorithm"]``, so a subclass runs in every learner), on its own copy of the
    environments, with its own seeds (environments and noise) and no logging.

    :param job: What the main process sent: ``algorithm``, ``model``, ``env`` (bytes: a copy of the
        model's envs; or a list of bytes: each learner's share of them, by rank), ``overrides`` (the
        attributes of one learner of a split, see :mod:`~sb3_noisy_a3c.parallel.split`), ``seed``, ``threads``
    :param rank: The learner's rank (its seeds are ``seed + rank * SEED_STRIDE``)
    :param device: Torch device of the replica
    """
    set_worker_threads(job["threads"])
    env_bytes = job["env"][rank] if isinstance(job["env"], list) else job["env"]
    env = cloudpickle.loads(env_bytes)
    model: ParallelAlgorithm = job["algorithm"].load(io.BytesIO(job["model"]), env=env, device=device)
    for name, value in job.get("overrides", {}).items():
        setattr(model, name, value)
    model._last_obs = None  # this learner's own environments start fresh
    model.set_random_seed(job["seed"] + rank * SEED_STRIDE)
    model.set_logger(null_logger())
    return model


def null_logger() -> Logger:
    """A logger that writes nothing: workers other than the main one do not log."""
    return Logger(folder=None, output_formats=[])
