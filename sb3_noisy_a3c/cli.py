"""Command line: ``noisy-a3c`` (or ``python -m sb3_noisy_a3c``).

``noisy-a3c`` alone runs the main job: the improved variant against standard A3C on CartPole-v0,
printing a Table III-style comparison and writing a plot.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml

from sb3_noisy_a3c import __version__
from sb3_noisy_a3c.common.envs import env_spec, is_atari, make_env
from sb3_noisy_a3c.presets import PRESETS

ALGOS: tuple[str, ...] = ("noisy_a3c", "noisy_ppo")


class CliError(Exception):
    """An error reported to the user as one line."""


def _algo_class(name: str) -> Any:
    from sb3_noisy_a3c import NoisyA3C, NoisyPPO

    classes = {"noisy_a3c": NoisyA3C, "noisy_ppo": NoisyPPO}
    if name not in classes:
        raise CliError(f"unknown algorithm {name!r}; accepted: {', '.join(ALGOS)}")
    return classes[name]


def check_env_id(env_id: str) -> None:
    """
    Raise a one-line CliError unless ``env_id`` is registered.

    :param env_id: Gymnasium environment id
    """
    try:
        env_spec(env_id)
    except (gym.error.Error, ModuleNotFoundError) as exc:
        raise CliError(f"unknown environment id {env_id!r}: {exc}") from None


def _parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    from sb3_noisy_a3c.common.hyperparams import parse_value

    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise CliError(f"--hyperparams takes key=value pairs, got {item!r}")
        out[key] = parse_value(key, yaml.safe_load(raw))
    return out


def cmd_train(args: argparse.Namespace) -> int:
    from sb3_noisy_a3c.common.hyperparams import load_hyperparams, split_hyperparams
    from sb3_noisy_a3c.presets import get_preset

    algo_cls = _algo_class(args.algo)
    check_env_id(args.env)
    hyperparams = load_hyperparams(args.env, args.conf_file, args.algo, atari=is_atari(args.env))
    hyperparams.update(_parse_overrides(args.hyperparams))  # run settings (n_envs, ...) too
    run, kwargs = split_hyperparams(hyperparams)
    policy = str(run.get("policy", "NoisyMlpPolicy"))
    if args.preset is not None:
        if args.algo != "noisy_a3c":
            raise CliError("--preset applies to noisy_a3c only")
        policy, kwargs = get_preset(args.preset).apply(policy, kwargs)
    rank, world = int(os.environ.get("RANK", "0")), int(os.environ.get("WORLD_SIZE", "1"))
    if args.n_workers is not None or args.update is not None or world > 1:
        # both algorithms take parallel learners (NoisyPPO refuses update="async" itself, saying why)
        kwargs["n_workers"] = world if world > 1 else (args.n_workers or 1)
        if args.update is not None:
            kwargs["update"] = args.update
    n_envs = args.n_envs or int(run.get("n_envs", 1))
    timesteps = args.timesteps if args.timesteps is not None else int(run.get("n_timesteps", 100_000))
    env = make_env(args.env, n_envs, args.seed + rank * 10_007)
    try:
        model = algo_cls(policy, env, seed=args.seed, tensorboard_log=args.tensorboard_log, verbose=args.verbose, **kwargs)
    except TypeError as exc:
        raise CliError(f"bad hyperparameter for {args.algo}: {exc}") from None
    model.learn(timesteps, progress_bar=not args.no_progress_bar and rank == 0)
    if rank > 0:  # under torchrun, rank 0 saves and reports
        return 0
    output = Path(args.output or Path("logs") / args.algo / f"{args.env}_{args.seed}")
    output.parent.mkdir(parents=True, exist_ok=True)
    model.save(output)
    print(f"saved {output.with_suffix('.zip')}")
    _print_evaluation(model, args.env, args.eval_episodes, args.seed + 10_000)
    return 0


def _print_evaluation(model: Any, env_id: str, episodes: int, seed: int) -> None:
    from stable_baselines3.common.evaluation import evaluate_policy

    env = make_env(env_id, 1, seed, evaluation=True)
    mean, std = evaluate_policy(model, env, n_eval_episodes=episodes, deterministic=True)
    env.close()
    print(f"evaluation on {env_id}: {mean:.2f} ± {std:.2f} over {episodes} episodes (mean weights, greedy)")


def cmd_eval(args: argparse.Namespace) -> int:
    from stable_baselines3.common.save_util import load_from_zip_file

    if args.algo != "auto":
        _algo_class(args.algo)
    check_env_id(args.env)
    path = Path(args.path)
    if not path.exists() and not path.with_suffix(".zip").exists():
        raise CliError(f"no saved model at {path}")
    algo = args.algo
    try:
        if algo == "auto":
            data, _, _ = load_from_zip_file(path)
            algo = "noisy_ppo" if data is not None and "clip_range" in data else "noisy_a3c"
        model = _algo_class(algo).load(path, device="cpu")
    except Exception as exc:  # not a zip, not an SB3 save, another algorithm's save
        raise CliError(f"cannot load a {algo} model from {path}: {type(exc).__name__}: {exc}") from None
    _print_evaluation(model, args.env, args.episodes, args.seed)
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    import torch as th

    from sb3_noisy_a3c.experiments import compare
    from sb3_noisy_a3c.presets import get_preset

    for name in (args.baseline, args.candidate):
        get_preset(name)
    check_env_id(args.env)
    th.set_num_threads(args.threads)
    print(
        f"Training {args.candidate} and {args.baseline} on {args.env}, seeds {' '.join(map(str, args.seeds))} "
        f"({args.threads} torch thread(s); on 2 cores a CartPole-v0 run takes about 10 s)",
        flush=True,
    )
    _, _, table, paths = compare(
        env_id=args.env,
        baseline=args.baseline,
        candidate=args.candidate,
        seeds=args.seeds,
        timesteps=args.timesteps,
        out_dir=args.out,
        n_eval_episodes=args.eval_episodes,
        hyperparams_file=args.conf_file,
        log=lambda line: print(line, flush=True),
    )
    print()
    print(table)
    for kind, path in paths.items():
        print(f"{kind:>8}: {path}")
    return 0


def cmd_zoo(args: argparse.Namespace) -> int:
    from sb3_noisy_a3c import zoo

    zoo.run(args.zoo_command, args.zoo_args)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="noisy-a3c",
        description="NoisyA3C for Stable-Baselines3. Without a command: compare the improved variant with "
        "standard A3C on CartPole-v0 (Table III).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command")

    compare = sub.add_parser("compare", help="train two presets over seeds, print Table III and write a plot")
    compare.add_argument("--env", default="CartPole-v0")
    compare.add_argument("--baseline", default="a3c", help=f"preset: {', '.join(PRESETS)}")
    compare.add_argument("--candidate", default="improved-indep", help=f"preset: {', '.join(PRESETS)}")
    compare.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=[100, 101, 102, 103, 104],
        help="seeds (default: 100-104, held out from the hyperparameter tuning)",
    )
    compare.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest for small MLPs)")
    compare.add_argument("--timesteps", type=int, default=None, help="env steps per run (default: the YAML's)")
    compare.add_argument("--eval-episodes", type=int, default=20)
    compare.add_argument("--out", default="noisy_a3c_results", help="output folder")
    compare.add_argument("--conf-file", default=None, help="rl-zoo YAML hyperparameter file")
    compare.set_defaults(func=cmd_compare)

    train = sub.add_parser("train", help="train one model and save it")
    train.add_argument("--env", required=True, help="Gymnasium id, e.g. CartPole-v0")
    train.add_argument("--algo", default="noisy_a3c", help=f"one of {', '.join(ALGOS)}")
    train.add_argument("--preset", default=None, help=f"variant of the paper (noisy_a3c): {', '.join(PRESETS)}")
    train.add_argument("--timesteps", type=int, default=None, help="env steps (default: the YAML's n_timesteps)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--n-envs", type=int, default=None)
    train.add_argument(
        "--n-workers", type=int, default=None, help="learner processes (under torchrun: the number of processes)"
    )
    train.add_argument("--update", default=None, help="averaged (default) or async (noisy_a3c only), with --n-workers > 1")
    train.add_argument("--tensorboard-log", default=None)
    train.add_argument("--conf-file", default=None, help="rl-zoo YAML hyperparameter file")
    train.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE", help="override hyperparameters")
    train.add_argument("--output", default=None, help="model path (default logs/ALGO/ENV_SEED.zip)")
    train.add_argument("--eval-episodes", type=int, default=10)
    train.add_argument("--no-progress-bar", action="store_true")
    train.add_argument("--verbose", type=int, default=0)
    train.set_defaults(func=cmd_train)

    zoo = sub.add_parser("zoo", help="run rl_zoo3's train or enjoy with noisy_a3c and noisy_ppo registered")
    zoo.add_argument("zoo_command", metavar="{train,enjoy}", help="rl_zoo3 script to run")
    zoo.add_argument("zoo_args", nargs=argparse.REMAINDER, help="rl_zoo3's own flags (--env, -n, --seed, -f, ...)")
    zoo.set_defaults(func=cmd_zoo)

    ev = sub.add_parser("eval", help="evaluate a saved model")
    ev.add_argument("path")
    ev.add_argument("--env", required=True)
    ev.add_argument("--algo", default="auto", help=f"auto (detect) or one of {', '.join(ALGOS)}")
    ev.add_argument("--episodes", type=int, default=10)
    ev.add_argument("--seed", type=int, default=0)
    ev.set_defaults(func=cmd_eval)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``noisy-a3c``; returns the exit status."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    # The paper's benchmark is CartPole-v0; gymnasium warns on every make() that v1 exists
    warnings.filterwarnings("ignore", message=r".*The environment CartPole-v0 is out of date.*")
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        args = parser.parse_args(["compare", *(argv or [])])
    try:
        return int(args.func(args))
    except (CliError, ValueError) as exc:
        print(f"noisy-a3c: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("noisy-a3c: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
