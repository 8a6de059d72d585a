"""rl-baselines3-zoo integration: ``noisy-a3c zoo train|enjoy|optimize|record-video|push-to-hub ...`` runs rl_zoo3's
own scripts with ``noisy_a3c`` and ``noisy_ppo`` registered.

rl_zoo3 has no plugin mechanism. Its algorithms live in one dict (``rl_zoo3.utils.ALGOS``, imported by
reference into ``rl_zoo3``, ``rl_zoo3.train``, ``rl_zoo3.exp_manager``, ``rl_zoo3.enjoy``, ``record_video`` and
``push_to_hub``), so adding the two algorithms to it registers them everywhere; ``-optimize`` reads two more
dicts, ``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER`` and ``HYPERPARAMS_CONVERTER``, which get the samplers
of :mod:`sb3_noisy_a3c.zoo_samplers`.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import runpy
import sys
from collections.abc import Sequence
from typing import Any

from sb3_noisy_a3c.common.hyperparams import default_hyperparams_file

#: ``noisy-a3c zoo`` commands and the rl_zoo3 module each runs (``optimize`` is ``train -optimize``)
ZOO_SCRIPTS: dict[str, str] = {
    "train": "rl_zoo3.train",
    "enjoy": "rl_zoo3.enjoy",
    "optimize": "rl_zoo3.train",
    "record-video": "rl_zoo3.record_video",
    "push-to-hub": "rl_zoo3.push_to_hub",
}
ZOO_COMMANDS: tuple[str, ...] = tuple(ZOO_SCRIPTS)
#: rl_zoo3's own spellings, accepted too (``python -m rl_zoo3.record_video``)
ZOO_ALIASES: dict[str, str] = {"record_video": "record-video", "push_to_hub": "push-to-hub"}
ZOO_ALGOS: tuple[str, ...] = ("noisy_a3c", "noisy_ppo")


def register() -> None:
    """Add ``noisy_a3c`` and ``noisy_ppo`` to rl_zoo3's algorithms and to its Optuna samplers and converters."""
    import rl_zoo3.hyperparams_opt
    import rl_zoo3.utils

    from sb3_noisy_a3c import NoisyA3C, NoisyPPO
    from sb3_noisy_a3c.zoo_samplers import CONVERTERS, SAMPLERS

    rl_zoo3.utils.ALGOS["noisy_a3c"] = NoisyA3C
    rl_zoo3.utils.ALGOS["noisy_ppo"] = NoisyPPO
    rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER.update(SAMPLERS)
    rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER.update(CONVERTERS)


def _hub_compat() -> None:
    """
    rl_zoo3 2.9's ``push_to_hub`` imports ``huggingface_sb3.push_to_hub.generate_metadata``, which
    sb3-team-hf-integration 3.2 (the ``huggingface_sb3`` that rl_zoo3 requires) names ``_generate_metadata``
    and which returns a ``ModelCardData`` where rl_zoo3 expects the dict it writes into the model card: add the
    public name, returning that dict.
    """
    # importlib, not ``import ... as``: the package's attribute ``push_to_hub`` is the function of that name
    hub = importlib.import_module("huggingface_sb3.push_to_hub")

    if not hasattr(hub, "generate_metadata") and hasattr(hub, "_generate_metadata"):

        def generate_metadata(model_name: str, env_id: str, mean_reward: float, std_reward: float) -> dict[str, Any]:
            return dict(hub._generate_metadata(model_name, env_id, mean_reward, std_reward).to_dict())

        hub.generate_metadata = generate_metadata  # type: ignore[attr-defined]


def register_env(env_id: str) -> None:
    """
    Register what ``env_id`` needs before rl_zoo3 builds it: the ``gymnasium.envs`` entry point of its namespace
    (``robot_envs/CupHandover-v0`` without ``--gym-packages robot_envs``), ALE's games. An unknown id is left
    to rl_zoo3, which reports it.

    :param env_id: Gymnasium environment id
    """
    from sb3_noisy_a3c.common.envs import env_spec

    with contextlib.suppress(Exception):
        env_spec(env_id)


def canonical_command(command: str) -> str:
    """
    The ``noisy-a3c zoo`` command named ``command`` (rl_zoo3's ``record_video``/``push_to_hub`` spellings too).

    :param command: ``train``, ``enjoy``, ``optimize``, ``record-video`` or ``push-to-hub``
    :raise ValueError: Any other name
    """
    command = ZOO_ALIASES.get(command, command)
    if command not in ZOO_SCRIPTS:
        raise ValueError(f"Unknown zoo command {command!r}; accepted: {', '.join(ZOO_COMMANDS)}")
    return command


def zoo_argv(command: str, argv: Sequence[str]) -> list[str]:
    """
    rl_zoo3's arguments: ``--algo noisy_a3c`` unless given, for ``train`` and ``optimize`` the packaged
    hyperparameter file as ``--conf-file`` unless one is given, and for ``optimize`` the flag ``-optimize``.

    :param command: One of :data:`ZOO_COMMANDS`
    :param argv: The user's rl_zoo3 arguments
    """
    command = canonical_command(command)
    args = list(argv)
    if "--algo" not in args:
        args = ["--algo", "noisy_a3c", *args]
    index = args.index("--algo") + 1
    algo = args[index] if index < len(args) else ""
    if command in ("train", "optimize") and not {"-conf", "--conf-file"} & set(args) and algo in ZOO_ALGOS:
        args += ["--conf-file", str(default_hyperparams_file(algo))]
    if command == "optimize" and not {"-optimize", "--optimize-hyperparameters"} & set(args):
        args.append("-optimize")
    return args


def run(command: str, argv: Sequence[str]) -> None:
    """
    Run one of rl_zoo3's scripts with the noisy algorithms registered.

    :param command: One of :data:`ZOO_COMMANDS` (``optimize`` runs ``train -optimize``)
    :param argv: rl_zoo3's usual arguments (``--env``, ``-n``, ``--seed``, ``--eval-freq``, ``-f``, ...)
    """
    command = canonical_command(command)
    args = zoo_argv(command, argv)
    register()
    if "--env" in args[:-1]:
        register_env(args[args.index("--env") + 1])
    if command in ("record-video", "push-to-hub"):
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # pygame's rgb_array rendering without a display
    saved = sys.argv
    sys.argv = [f"rl_zoo3 {command}", *args]
    try:
        if command in ("train", "optimize"):
            from rl_zoo3.train import train

            train()
        elif command == "enjoy":
            from rl_zoo3.enjoy import enjoy

            enjoy()
        else:  # record_video and push_to_hub are scripts: their code runs under ``if __name__ == "__main__"``
            if command == "push-to-hub":
                _hub_compat()
            runpy.run_module(ZOO_SCRIPTS[command], run_name="__main__", alter_sys=False)
    finally:
        sys.argv = saved
