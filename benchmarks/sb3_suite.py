"""Run Stable-Baselines3's own tests with NoisyA3C in A2C's place.

SB3's tests are not part of this project: point the script at the ``tests`` folder of a checkout
of the SB3 repository (the same version as the installed ``stable_baselines3``, or close to it)::

    git clone --depth 1 https://github.com/DLR-RM/stable-baselines3 /tmp/sb3
    python benchmarks/sb3_suite.py /tmp/sb3/tests                     # NoisyA3C, SB3's policies
    python benchmarks/sb3_suite.py /tmp/sb3/tests --policies noisy    # noisy policies under SB3's names
    python benchmarks/sb3_suite.py /tmp/sb3/tests --policies a2c      # SB3's A2C itself (the baseline)

Before pytest collects anything, ``stable_baselines3.A2C`` and ``stable_baselines3.a2c.A2C`` are
rebound to a subclass of :class:`~sb3_noisy_a3c.NoisyA3C` named ``A2C`` (so that SB3's test ids and
``-k "A2C or a2c"`` still select the A2C cases). With ``--policies noisy`` that subclass maps
``MlpPolicy``/``CnnPolicy``/``MultiInputPolicy`` onto the noisy policies. Arguments after ``--`` go
to pytest unchanged; without any, the files and selection of docs/modules/noisy_a3c.md are run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, ClassVar

#: SB3's test files that exercise A2C through its public API
DEFAULT_FILES: tuple[str, ...] = (
    "test_save_load.py",
    "test_predict.py",
    "test_identity.py",
    "test_callbacks.py",
    "test_run.py",
    "test_deterministic.py",
    "test_dict_env.py",
    "test_cnn.py",
    "test_train_eval_mode.py",
)
POLICY_VARIANTS: tuple[str, ...] = ("sb3", "noisy", "a2c")


def make_stand_in(policies: str) -> type:
    """
    The class that takes A2C's place.

    :param policies: ``"sb3"`` (NoisyA3C with SB3's policy names as they are), ``"noisy"`` (SB3's names
        mapped onto the noisy policies) or ``"a2c"`` (SB3's A2C, unchanged)
    :return: The class, named ``A2C``
    """
    from stable_baselines3 import A2C as SB3A2C
    from stable_baselines3.common.policies import BasePolicy

    from sb3_noisy_a3c import NoisyA3C
    from sb3_noisy_a3c.policies import NoisyActorCriticCnnPolicy, NoisyActorCriticPolicy, NoisyMultiInputActorCriticPolicy

    if policies == "a2c":
        return SB3A2C
    if policies == "sb3":
        return type("A2C", (NoisyA3C,), {"__module__": __name__})

    class A2C(NoisyA3C):
        policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
            **NoisyA3C.policy_aliases,
            "MlpPolicy": NoisyActorCriticPolicy,
            "CnnPolicy": NoisyActorCriticCnnPolicy,
            "MultiInputPolicy": NoisyMultiInputActorCriticPolicy,
        }

    return A2C


def rebind_a2c(stand_in: type) -> None:
    """
    Make ``from stable_baselines3 import A2C`` (and ``from stable_baselines3.a2c import A2C``) give ``stand_in``.

    :param stand_in: The class to hand out
    """
    import stable_baselines3
    import stable_baselines3.a2c

    stable_baselines3.A2C = stand_in  # type: ignore[misc,assignment]
    stable_baselines3.a2c.A2C = stand_in  # type: ignore[misc,assignment]


class _Markers:
    """pytest plugin: SB3's own marker (its setup.cfg is not there to declare it)."""

    def pytest_configure(self, config: Any) -> None:
        config.addinivalue_line("markers", "expensive: SB3's slow tests")


def main(argv: list[str] | None = None) -> int:
    """
    Parse the arguments, rebind A2C and run pytest on SB3's tests.

    :param argv: Command-line arguments (default: ``sys.argv[1:]``)
    :return: pytest's exit code
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tests", type=Path, help="the tests folder of an SB3 checkout")
    parser.add_argument("--policies", choices=POLICY_VARIANTS, default="sb3", help="what takes A2C's place (default: sb3)")
    parser.epilog = "Arguments after -- go to pytest (default: the nine files, -k 'A2C or a2c')"
    argv = list(sys.argv[1:] if argv is None else argv)
    split = argv.index("--") if "--" in argv else len(argv)
    args = parser.parse_args(argv[:split])
    pytest_args = argv[split + 1 :] or None
    tests: Path = args.tests
    missing = [name for name in DEFAULT_FILES if not (tests / name).is_file()]
    if not tests.is_dir() or missing:
        parser.error(f"{tests} is not SB3's tests folder (missing: {', '.join(missing) or 'the folder'})")

    import pytest

    rebind_a2c(make_stand_in(args.policies))
    pytest_args = pytest_args or [*(str(tests / name) for name in DEFAULT_FILES), "-k", "A2C or a2c"]
    # SB3's configuration is not in its tests folder; keep this project's out too
    options = ["-p", "no:cacheprovider", "--rootdir", str(tests), "-c", "/dev/null"]
    return int(pytest.main([*options, *pytest_args], plugins=[_Markers()]))


if __name__ == "__main__":
    sys.exit(main())
