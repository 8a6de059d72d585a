"""What the handover scripts share that is not a metric (those are :mod:`robot_envs.metrics`): the tasks, the
evaluation seeds, the algorithms a run may be trained with, and a training run's summary.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from robot_envs.registration import ENV_ID, V2_ENV_ID, VELOCITY_ENV_ID

#: The tasks: v0, the agent picks the servo's directions; v1, the agent sets the gripper's velocity; v2, the same
#: with a person's moving hand, cups in any pose and late, lossy perception
ENVS: dict[str, str] = {"v0": ENV_ID, "v1": VELOCITY_ENV_ID, "v2": V2_ENV_ID}
#: The algorithms a handover agent is trained with (their packaged YAML files hold the blocks of both tasks)
ALGOS: tuple[str, ...] = ("noisy_a3c", "noisy_ppo")
#: The name a report gives each algorithm
ALGO_NAMES: dict[str, str] = {"noisy_a3c": "NoisyA3C", "noisy_ppo": "NoisyPPO"}
#: The first evaluation seed: seeds 1000.. are never used in training (training seeds come from the model's seed)
EVAL_SEED = 1000


def algo_class(algo: str) -> Any:
    """
    The class that loads a saved model of ``algo``.

    :param algo: One of :data:`ALGOS`
    :raise ValueError: Another name (the message lists the accepted ones)
    """
    from sb3_noisy_a3c import NoisyA3C, NoisyPPO

    classes = {"noisy_a3c": NoisyA3C, "noisy_ppo": NoisyPPO}
    if algo not in classes:
        raise ValueError(f"unknown algorithm {algo!r}; accepted: {', '.join(ALGOS)}")
    return classes[algo]


def load_training(folder: Path) -> tuple[str, dict[str, Any] | None]:
    """
    A training run's label and summary.

    :param folder: The run's folder
    :return: ``"seed S"`` from its ``training.json`` (else the folder's name), and that summary (None without one)
    """
    info = folder / "training.json"
    training = json.loads(info.read_text()) if info.exists() else None
    return (f"seed {training['seed']}" if training else folder.name), training
