"""Which algorithm class saved an SB3 model zip, read from the file's own data.

SB3's ``load`` builds the calling class from whatever zip it is given: ``A2C.load`` of a PPO file builds an A2C
with PPO's settings, or fails on a bare ``AssertionError`` where the two disagree. The package's algorithms
write their class into the files they save (:data:`SAVED_BY_KEY`); for files saved by SB3's and sb3-contrib's
own classes, the class is read from the policy class and the settings only one algorithm has.
"""

from __future__ import annotations

import io
import pathlib
from typing import Any

#: The data entry in which the package's algorithms name the class that saved the file ("module.Class")
SAVED_BY_KEY = "saved_by_class"

#: Policy modules whose files one algorithm saves
_POLICY_MODULES: tuple[tuple[str, str], ...] = (
    ("sb3_noisy_a3c.recurrent_ppo.", "sb3_noisy_a3c.NoisyRecurrentPPO"),
    ("stable_baselines3.dqn.", "stable_baselines3.DQN"),
    ("stable_baselines3.sac.", "stable_baselines3.SAC"),
    ("stable_baselines3.td3.", "stable_baselines3.TD3 (or DDPG)"),
    ("sb3_contrib.qrdqn.", "sb3_contrib.QRDQN"),
    ("sb3_contrib.tqc.", "sb3_contrib.TQC"),
    ("sb3_contrib.crossq.", "sb3_contrib.CrossQ"),
    ("sb3_contrib.ars.", "sb3_contrib.ARS"),
    ("sb3_contrib.common.maskable.", "sb3_contrib.MaskablePPO"),
    ("sb3_contrib.common.recurrent.", "sb3_contrib.RecurrentPPO"),
)
#: Settings only one on-policy algorithm saves (the actor-critic policies are shared by A2C, PPO and TRPO)
_ON_POLICY_KEYS: tuple[tuple[str, str], ...] = (
    ("cg_max_steps", "sb3_contrib.TRPO"),
    ("clip_range", "stable_baselines3.PPO"),
)


def saved_by(data: dict[str, Any]) -> str | None:
    """
    The class that saved a model, from the data of its zip (``load_from_zip_file``'s first value).

    :param data: The saved attributes
    :return: ``"module.Class"`` (or a short description for SB3's classes), None when the data does not tell
    """
    named = data.get(SAVED_BY_KEY)
    if isinstance(named, str):
        return named
    policy = data.get("policy_class")
    module = getattr(policy, "__module__", "") if isinstance(policy, type) else ""
    for prefix, name in _POLICY_MODULES:
        if module.startswith(prefix):
            return name
    if module.startswith("sb3_noisy_a3c."):  # the package's own files from before they named their class
        return "sb3_noisy_a3c.NoisyPPO" if "clip_range" in data else "sb3_noisy_a3c.NoisyA3C"
    if module.startswith("stable_baselines3.common.policies"):
        for key, name in _ON_POLICY_KEYS:
            if key in data:
                return name
        if "n_steps" in data and "n_epochs" not in data:
            return "stable_baselines3.A2C"
    return None


def class_name(cls: type) -> str:
    """``"module.Class"`` of a class, the package's public module where it has one."""
    module = cls.__module__
    if module.startswith("sb3_noisy_a3c."):
        module = "sb3_noisy_a3c"
    elif module.startswith("stable_baselines3."):
        module = "stable_baselines3"
    elif module.startswith("sb3_contrib."):
        module = "sb3_contrib"
    return f"{module}.{cls.__qualname__}"


def check_saved_by(cls: type, path: str | pathlib.Path | io.BufferedIOBase) -> None:
    """
    Refuse to load into ``cls`` a file that another algorithm saved, naming the class that saved it.

    ``cls`` loads files saved by itself and by its SB3 base classes (``NoisyA3C`` continues an SB3 ``A2C``
    model, ``NoisyPPO`` a ``PPO`` one). A file whose data does not tell is left to SB3's ``load``.

    :param cls: The class whose ``load`` was called
    :param path: The file (or a file-like object, read and rewound)
    :raises ValueError: The file was saved by a class that is neither ``cls`` nor one of its bases
    """
    import contextlib
    import zipfile

    from stable_baselines3.common.save_util import json_to_data, open_path

    start = path.tell() if isinstance(path, io.IOBase) else None
    try:  # only the attributes ("data"), not the weights: SB3's load reads those next
        # a file object is the caller's to close: ZipFile leaves a passed file open
        with contextlib.ExitStack() as stack:
            file = path if start is not None else stack.enter_context(open_path(path, "r", verbose=0, suffix="zip"))
            archive = stack.enter_context(zipfile.ZipFile(file))
            data = json_to_data(archive.read("data").decode()) if "data" in archive.namelist() else {}
    except Exception:  # not a zip, or not SB3's: SB3's own load says why
        return
    finally:
        if start is not None:
            path.seek(start)  # type: ignore[union-attr]
    saver = saved_by(data or {})
    if saver is None:
        return
    accepted = {class_name(base) for base in cls.__mro__}
    if saver.split(" ")[0] in accepted:
        return
    short = saver.split(".")[-1].split(" ")[0]
    raise ValueError(
        f"{path} was saved by {saver}, not by {class_name(cls)}: load it with {short}.load(). "
        f"{cls.__name__}.load accepts files saved by {', '.join(sorted(algorithm_names(cls)))}"
    )


def algorithm_names(cls: type) -> set[str]:
    """The names of ``cls`` and its bases that are algorithms (not mixins or ``object``)."""
    from stable_baselines3.common.base_class import BaseAlgorithm

    abstract = ("BaseAlgorithm", "OnPolicyAlgorithm", "OffPolicyAlgorithm")
    return {class_name(base) for base in cls.__mro__ if issubclass(base, BaseAlgorithm) and base.__name__ not in abstract}


__all__ = ["SAVED_BY_KEY", "algorithm_names", "check_saved_by", "class_name", "saved_by"]
