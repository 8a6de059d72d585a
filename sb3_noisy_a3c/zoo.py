"""rl-baselines3-zoo integration: ``noisy-a3c zoo train|enjoy ...`` runs rl_zoo3's own scripts.

rl_zoo3 has no plugin mechanism; its algorithms live in one dict (``rl_zoo3.utils.ALGOS``, imported by
reference into ``rl_zoo3``, ``rl_zoo3.train``, ``rl_zoo3.exp_manager`` and ``rl_zoo3.enjoy``), so adding
``noisy_a3c`` and ``noisy_ppo`` to it registers them everywhere.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from sb3_noisy_a3c.common.hyperparams import default_hyperparams_file

ZOO_COMMANDS: tuple[str, ...] = ("train", "enjoy")


def register() -> None:
    """Add ``noisy_a3c`` and ``noisy_ppo`` to rl_zoo3's algorithms."""
    import rl_zoo3.utils

    from sb3_noisy_a3c import NoisyA3C, NoisyPPO

    rl_zoo3.utils.ALGOS["noisy_a3c"] = NoisyA3C
    rl_zoo3.utils.ALGOS["noisy_ppo"] = NoisyPPO


def zoo_argv(command: str, argv: Sequence[str]) -> list[str]:
    """
    rl_zoo3's arguments: ``--algo noisy_a3c`` unless given, and for ``train`` the packaged
    hyperparameter file as ``--conf-file`` unless one is given.

    :param command: ``train`` or ``enjoy``
    :param argv: The user's rl_zoo3 arguments
    """
    if command not in ZOO_COMMANDS:
        raise ValueError(f"Unknown zoo command {command!r}; accepted: {', '.join(ZOO_COMMANDS)}")
    args = list(argv)
    if "--algo" not in args:
        args = ["--algo", "noisy_a3c", *args]
    algo = args[args.index("--algo") + 1]
    if command == "train" and not {"-conf", "--conf-file"} & set(args) and algo in ("noisy_a3c", "noisy_ppo"):
        args += ["--conf-file", str(default_hyperparams_file(algo))]
    return args


def run(command: str, argv: Sequence[str]) -> None:
    """
    Run rl_zoo3's ``train`` or ``enjoy`` with the noisy algorithms registered.

    :param command: ``train`` or ``enjoy``
    :param argv: rl_zoo3's usual arguments (``--env``, ``-n``, ``--seed``, ``--eval-freq``, ``-f``, ...)
    """
    args = zoo_argv(command, argv)
    register()
    saved = sys.argv
    sys.argv = [f"rl_zoo3 {command}", *args]
    try:
        if command == "train":
            from rl_zoo3.train import train

            train()
        else:
            from rl_zoo3.enjoy import enjoy

            enjoy()
    finally:
        sys.argv = saved
