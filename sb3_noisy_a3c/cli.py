"""Command line: ``noisy-a3c`` (or ``python -m sb3_noisy_a3c``).

``noisy-a3c`` alone runs the main job: the package's recommended preset against standard A3C on CartPole-v0,
printing a Table III-style comparison and writing a plot.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
import warnings
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import gymnasium as gym
import yaml
from stable_baselines3.common.vec_env import VecNormalize

from sb3_noisy_a3c import __version__
from sb3_noisy_a3c.common.envs import VECNORMALIZE_SUFFIX, env_spec, evaluation_normalization, is_atari, make_env
from sb3_noisy_a3c.presets import ALL_PRESETS, RECOMMENDED_PRESET
from sb3_noisy_a3c.zoo import ZOO_ALIASES, ZOO_COMMANDS

ALGOS: tuple[str, ...] = ("noisy_a3c", "noisy_ppo")


#: The line a bare ``noisy-a3c`` prints before it runs the main job
MAIN_JOB_HINT = (
    "noisy-a3c: running the main job (noisy-a3c compare: Table III on CartPole-v0); "
    "other commands: train, eval, compare, zoo (see noisy-a3c --help)"
)


class CliError(Exception):
    """An error reported to the user as one line."""


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (``PROG: error: MESSAGE (see PROG --help)``), as the CLI's own."""

    def error(self, message: str) -> NoReturn:
        # "invalid choice: 'x' (choose from 'a', 'b')" in the wording of the package's other errors
        choice = re.fullmatch(r"(.*invalid choice: .*?) \(choose from (.*)\)", message)
        if choice is not None:
            message = f"{choice[1]}; accepted values: {choice[2].replace(chr(39), '')}"
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _algo_class(name: str) -> Any:
    from sb3_noisy_a3c import NoisyA3C, NoisyPPO

    classes = {"noisy_a3c": NoisyA3C, "noisy_ppo": NoisyPPO}
    if name not in classes:
        raise CliError(f"unknown algorithm {name!r}; accepted: {', '.join(ALGOS)}")
    return classes[name]


def check_env_id(env_id: str) -> None:
    """
    Raise a one-line CliError unless ``env_id`` is registered (the package's own ``robot_envs/...`` ids through
    their ``gymnasium.envs`` entry point, ``module:env_id`` ids after importing the module).

    :param env_id: Gymnasium environment id
    """
    try:
        env_spec(env_id)
    except (gym.error.Error, ModuleNotFoundError) as exc:
        raise CliError(f"unknown environment id {env_id!r}: {exc}") from None


def check_int(flag: str, value: int | None, minimum: int = 1, off: int | None = None) -> None:
    """
    Raise a one-line CliError unless ``value`` is None (not given), ``>= minimum`` or the "off" value.

    :param flag: The option, for the message (``--n-envs``)
    :param value: The parsed value
    :param minimum: Smallest accepted value
    :param off: A value outside the range that means "off" (rl-zoo's ``-1``), or None
    """
    if value is None or value >= minimum or (off is not None and value == off):
        return
    accepted = f"an integer >= {minimum}" + ("" if off is None else f", or {off} for off")
    raise CliError(f"{flag} must be {accepted}, got {value}")


def import_gym_packages(modules: Sequence[str]) -> None:
    """
    Import the modules of ``--gym-packages`` (rl-zoo's option), whose import registers their envs.

    :param modules: Module names
    """
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise CliError(f"--gym-packages: cannot import {module!r}: {exc}") from None


def check_device(device: str | None) -> None:
    """
    Raise a one-line CliError unless ``device`` is None, ``auto`` or a torch device (``cpu``, ``cuda``, ``cuda:1``).

    :param device: The value of ``--device``
    """
    if device is None or device == "auto":
        return
    import torch as th

    try:
        th.device(device)
    except RuntimeError:
        raise CliError(f"--device must be auto or a torch device (cpu, cuda, cuda:0, mps), got {device!r}") from None


def _parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``key:value`` (rl-zoo's ``-params``) or ``key=value`` (``--hyperparams``): split at the first of ``:``/``=``."""
    from sb3_noisy_a3c.common.hyperparams import parse_value

    out: dict[str, Any] = {}
    for item in items:
        cut = min((i for i in (item.find(":"), item.find("=")) if i >= 0), default=-1)
        key, raw = (item[:cut], item[cut + 1 :]) if cut >= 0 else ("", "")
        if not key:
            raise CliError(f"-params/--hyperparams takes key:value (or key=value) pairs, got {item!r}")
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError:
            value = raw  # rl-zoo's Python notations (policy_kwargs:dict(...)) are not YAML
        out[key] = parse_value(key, value)
    return out


def _parse_env_kwargs(items: Sequence[str]) -> dict[str, Any]:
    """rl-zoo's ``--env-kwargs key:value``, the values read as YAML (``render_mode:rgb_array``, ``max_steps:50``)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition(":")
        if not sep or not key:
            raise CliError(f"--env-kwargs takes key:value pairs, got {item!r}")
        try:
            out[key] = yaml.safe_load(raw)
        except yaml.YAMLError as exc:
            raise CliError(f"--env-kwargs {key}: cannot read {raw!r}: {exc}") from None
    return out


def _check_model_file(path: Path, flag: str) -> Path:
    """The saved model at ``path`` (or ``path.zip``); a one-line CliError if it is missing or not a zip archive."""
    if not path.exists() and path.with_suffix(".zip").exists():
        path = path.with_suffix(".zip")
    if not path.is_file():
        raise CliError(f"no saved model at {path}" + ("" if flag == "PATH" else f" ({flag})"))
    if not zipfile.is_zipfile(path):
        raise CliError(
            f"cannot load {path}: it is not a zip archive; accepted: a model saved by noisy-a3c train, rl_zoo3 or "
            "model.save() (a .zip file)"
        )
    return path


def _check_train_numbers(args: argparse.Namespace) -> None:
    check_int("-n/--n-timesteps", args.timesteps)
    check_int("--seed", args.seed, minimum=0)
    check_int("--n-envs", args.n_envs)
    check_int("--n-workers", args.n_workers)
    check_int("--eval-episodes", args.eval_episodes, minimum=0)
    check_int("--eval-freq", args.eval_freq, off=-1)
    if args.eval_freq > 0 and args.eval_episodes == 0:
        raise CliError("--eval-freq evaluates during training: it needs --eval-episodes >= 1, got 0")
    check_int("--save-freq", args.save_freq, off=-1)
    check_int("--log-interval", args.log_interval, off=-1)
    check_int("--num-threads", args.num_threads, off=-1)


def _train_hyperparams(
    args: argparse.Namespace, trained_agent: Path | None, world: int
) -> tuple[dict[str, Any], str, dict[str, Any], dict[str, Any] | None]:
    """
    ``train``'s settings: the YAML block, then the preset, then ``-params``, then the command's flags.

    :param args: The parsed command line
    :param trained_agent: The checked ``-i`` model, or None
    :param world: The number of processes (``WORLD_SIZE`` under torchrun, else 1)
    :return: The run settings (``n_envs``, ``n_timesteps``, ...), the policy, the algorithm's keyword
        arguments and ``VecNormalize``'s (None: no normalisation)
    """
    from sb3_noisy_a3c.common.hyperparams import load_hyperparams, normalize_kwargs, split_hyperparams
    from sb3_noisy_a3c.presets import get_preset

    hyperparams = load_hyperparams(args.env, args.conf_file, args.algo, atari=is_atari(args.env))
    overrides = _parse_overrides(args.hyperparams)
    hyperparams.update(overrides)  # run settings (n_envs, ...) too
    run, kwargs = split_hyperparams(hyperparams)
    for key in ("n_envs", "n_timesteps"):
        if key in run and (isinstance(run[key], bool) or not isinstance(run[key], int | float) or run[key] < 1):
            raise CliError(f"{key} (of -params or the YAML block) must be a number >= 1, got {run[key]!r}")
    try:
        normalize = normalize_kwargs(run.get("normalize", False), float(kwargs.get("gamma", 0.99)))
    except ValueError as exc:
        raise CliError(str(exc)) from None
    policy = str(run.get("policy", "NoisyMlpPolicy"))
    if args.preset is not None:
        if args.algo != "noisy_a3c":
            raise CliError("--preset applies to noisy_a3c only")
        policy, kwargs = get_preset(args.preset).apply(policy, kwargs)
        # -params win over the preset too (policy_kwargs went in before it: the preset's noise applies to it)
        kwargs.update({k: v for k, v in overrides.items() if k in kwargs and k != "policy_kwargs"})
    if trained_agent is not None and (overrides or args.preset or args.n_workers or args.update or world > 1):
        raise CliError(
            "-i/--trained-agent continues the saved model with its own hyperparameters; accepted with it: "
            "no -params/--hyperparams, --preset, --n-workers or --update (and one process)"
        )
    if args.n_workers is not None or args.update is not None or world > 1:
        # both algorithms take parallel learners (NoisyPPO refuses update="async" itself, saying why)
        kwargs["n_workers"] = world if world > 1 else (args.n_workers or 1)
        if args.update is not None:
            kwargs["update"] = args.update
    if args.device is not None:
        kwargs["device"] = args.device
    return run, policy, kwargs, normalize


def _train_env(
    args: argparse.Namespace,
    n_envs: int,
    rank: int,
    env_kwargs: dict[str, Any],
    trained_agent: Path | None,
    normalize: dict[str, Any] | None,
) -> Any:
    """
    ``train``'s VecEnv: this process's envs (seeded apart from other ranks'), normalised as asked, or
    with the saved statistics of the model it continues.

    :param args: The parsed command line
    :param n_envs: Envs of this process
    :param rank: This process's rank (0 without torchrun)
    :param env_kwargs: ``--env-kwargs``
    :param trained_agent: The checked ``-i`` model, or None
    :param normalize: ``VecNormalize``'s keyword arguments, or None
    """
    env = make_env(args.env, n_envs, args.seed + rank * 10_007, vec_env=args.vec_env, env_kwargs=env_kwargs or None)
    stats = None if trained_agent is None else vecnormalize_path(trained_agent)
    if stats is not None and stats.exists():  # continue with the saved model's statistics, as rl-zoo does
        env = VecNormalize.load(str(stats), env)
    elif normalize is not None:
        env = VecNormalize(env, **normalize)
    return env


def _train_model(
    args: argparse.Namespace, algo_cls: Any, policy: str, kwargs: dict[str, Any], env: Any, trained_agent: Path | None
) -> Any:
    """
    The model ``train`` trains: a new one, or the ``-i`` model loaded onto ``env``.

    :param args: The parsed command line
    :param algo_cls: The algorithm's class
    :param policy: The policy of a new model
    :param kwargs: The algorithm's keyword arguments of a new model
    :param env: The training VecEnv
    :param trained_agent: The checked ``-i`` model, or None
    """
    try:
        if trained_agent is not None:
            return algo_cls.load(
                trained_agent,
                env=env,
                seed=args.seed,
                tensorboard_log=args.tensorboard_log,
                verbose=args.verbose,
                **({} if args.device is None else {"device": args.device}),
            )
        return algo_cls(policy, env, seed=args.seed, tensorboard_log=args.tensorboard_log, verbose=args.verbose, **kwargs)
    except TypeError as exc:
        raise CliError(f"bad hyperparameter for {args.algo}: {exc}") from None


def _save_and_evaluate(args: argparse.Namespace, model: Any, output: Path, env_kwargs: dict[str, Any]) -> None:
    """
    Save the trained model (and its ``VecNormalize`` statistics) at ``output``, then run the closing evaluation.

    :param args: The parsed command line
    :param model: The trained model
    :param output: The model's path, without ``.zip``
    :param env_kwargs: ``--env-kwargs``
    """
    output.parent.mkdir(parents=True, exist_ok=True)
    model.save(output)
    print(f"saved {output.with_suffix('.zip')}")
    train_norm = model.get_vec_normalize_env()
    if train_norm is not None:  # the statistics the policy needs, beside the model (`eval` reads them)
        train_norm.save(str(vecnormalize_path(output)))
        print(f"saved {vecnormalize_path(output)}")
    episodes = eval_episodes(args.env, args.eval_episodes)
    if episodes == 0 and args.eval_episodes is None:
        print(
            f"no closing evaluation: an episode of {args.env} takes up to a minute on 2 cores; --eval-episodes N runs "
            f"N of them, `noisy-a3c eval {output.with_suffix('.zip')} --env {args.env}` evaluates the saved model"
        )
    elif episodes == 0:
        print("no closing evaluation (--eval-episodes 0)")
    else:
        print(
            f"evaluating on {args.env}: {episodes} episode{'s' * (episodes > 1)} of the greedy policy "
            "(--eval-episodes N changes it, --eval-episodes 0 skips it)",
            flush=True,
        )
        _print_evaluation(model, args.env, episodes, args.seed + 10_000, env_kwargs, model.get_env())


def cmd_train(args: argparse.Namespace) -> int:
    """
    ``noisy-a3c train``: train one model, save it and evaluate it.

    :param args: The parsed command line
    :return: The exit status
    """
    # everything the user typed is checked before anything is built
    _check_train_numbers(args)
    check_device(args.device)
    env_kwargs = _parse_env_kwargs(args.env_kwargs)
    algo_cls = _algo_class(args.algo)
    import_gym_packages(args.gym_packages)
    check_env_id(args.env)
    trained_agent = None if args.trained_agent is None else _check_model_file(Path(args.trained_agent), "-i")
    rank, world = int(os.environ.get("RANK", "0")), int(os.environ.get("WORLD_SIZE", "1"))
    run, policy, kwargs, normalize = _train_hyperparams(args, trained_agent, world)
    n_envs = args.n_envs if args.n_envs is not None else int(run.get("n_envs", 1))
    timesteps = args.timesteps if args.timesteps is not None else int(run.get("n_timesteps", 100_000))
    output = Path(args.output or Path(args.log_folder) / args.algo / f"{args.env}_{args.seed}")
    if args.num_threads > 0:
        import torch as th

        th.set_num_threads(args.num_threads)
    env = _train_env(args, n_envs, rank, env_kwargs, trained_agent, normalize)
    model = _train_model(args, algo_cls, policy, kwargs, env, trained_agent)
    callbacks = _callbacks(args, output, n_envs, env_kwargs, model.get_env())
    learn_kwargs: dict[str, Any] = {} if args.log_interval < 1 else {"log_interval": args.log_interval}
    model.learn(
        timesteps,
        callback=callbacks or None,
        progress_bar=not args.no_progress_bar and rank == 0,
        reset_num_timesteps=trained_agent is None,
        **learn_kwargs,
    )
    if rank > 0:  # under torchrun, rank 0 saves and reports
        return 0
    _save_and_evaluate(args, model, output, env_kwargs)
    return 0


#: Episodes of ``train``'s evaluations when ``--eval-episodes`` is not given
DEFAULT_EVAL_EPISODES = 10
#: ... and for envs whose episodes take most of a minute of wall-clock, by namespace of the env id: the robot
#: env's run up to 60 s of simulated time with the camera in the loop, about 50 s on 2 cores for an untrained
#: agent, so its closing evaluation is asked for, not run by default (its training evaluations, ``--eval-freq``,
#: take one episode)
SLOW_ENV_EVAL_EPISODES = {"robot_envs": 0}


def eval_episodes(env_id: str, given: int | None) -> int:
    """
    The episodes of ``train``'s evaluations: ``--eval-episodes`` when given, else
    :data:`DEFAULT_EVAL_EPISODES`, or fewer for a slow env (:data:`SLOW_ENV_EVAL_EPISODES`).

    :param env_id: The env id as given to ``--env``
    :param given: ``--eval-episodes`` (None: not given)
    """
    if given is not None:
        return given
    return SLOW_ENV_EVAL_EPISODES.get(env_id.split("/")[0] if "/" in env_id else "", DEFAULT_EVAL_EPISODES)


def vecnormalize_path(model_path: Path) -> Path:
    """Where the CLI keeps a model's ``VecNormalize`` statistics: ``<model>_vecnormalize.pkl`` beside ``<model>.zip``."""
    base = model_path.with_suffix("") if model_path.suffix == ".zip" else model_path
    return base.with_name(base.name + VECNORMALIZE_SUFFIX)


def _callbacks(
    args: argparse.Namespace, output: Path, n_envs: int, env_kwargs: dict[str, Any], train_env: Any = None
) -> list[Any]:
    """rl-zoo's ``--eval-freq`` and ``--save-freq`` callbacks (their frequencies in env steps of all envs together)."""
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

    callbacks: list[Any] = []
    if args.eval_freq > 0:
        # EvalCallback copies the training envs' VecNormalize statistics into it before each evaluation
        eval_env = evaluation_normalization(
            train_env, make_env(args.env, 1, args.seed + 10_000, evaluation=True, env_kwargs=env_kwargs or None)
        )
        folder = f"{output}_eval"
        callbacks.append(
            EvalCallback(
                eval_env,
                n_eval_episodes=eval_episodes(args.env, args.eval_episodes) or 1,
                eval_freq=max(args.eval_freq // n_envs, 1),
                best_model_save_path=folder,
                log_path=folder,
                deterministic=True,
                verbose=args.verbose,
            )
        )
    if args.save_freq > 0:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(args.save_freq // n_envs, 1),
                save_path=f"{output}_checkpoints",
                name_prefix="rl_model",
                verbose=args.verbose,
            )
        )
    return callbacks


def _print_evaluation(
    model: Any,
    env_id: str,
    episodes: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    train_env: Any = None,
) -> None:
    from stable_baselines3.common.evaluation import evaluate_policy

    # under the training statistics when the training envs were normalised (a VecNormalize, or one loaded)
    env = evaluation_normalization(train_env, make_env(env_id, 1, seed, evaluation=True, env_kwargs=env_kwargs or None))
    mean, std = evaluate_policy(model, env, n_eval_episodes=episodes, deterministic=True)
    env.close()
    print(f"evaluation on {env_id}: {mean:.2f} ± {std:.2f} over {episodes} episodes (mean weights, greedy)")


def cmd_eval(args: argparse.Namespace) -> int:
    from stable_baselines3.common.save_util import load_from_zip_file

    check_int("--episodes", args.episodes)
    check_int("--seed", args.seed, minimum=0)
    check_device(args.device)
    env_kwargs = _parse_env_kwargs(args.env_kwargs)
    if args.algo != "auto":
        _algo_class(args.algo)
    import_gym_packages(args.gym_packages)
    check_env_id(args.env)
    path = _check_model_file(Path(args.path), "PATH")
    algo = args.algo
    try:
        data, _, _ = load_from_zip_file(path)
    except Exception as exc:  # a zip archive without SB3's files
        raise CliError(f"cannot load {path}: not a Stable-Baselines3 save ({type(exc).__name__}: {exc})") from None
    if data is None:
        raise CliError(f"cannot load {path}: not a Stable-Baselines3 save (the archive has no 'data' entry)")
    if algo == "auto":
        algo = "noisy_ppo" if "clip_range" in data else "noisy_a3c"
    try:
        model = _algo_class(algo).load(path, device=args.device)
    except Exception as exc:  # another algorithm's save, a policy class that is not ours
        raise CliError(f"cannot load {path} as a {algo} model: {type(exc).__name__}: {exc}") from None
    env = make_env(args.env, 1, args.seed, evaluation=True, env_kwargs=env_kwargs or None)
    if env.observation_space != model.observation_space or env.action_space != model.action_space:
        env.close()
        raise CliError(
            f"{path} was trained on observations {model.observation_space} and actions {model.action_space}; "
            f"{args.env} has {env.observation_space} and {env.action_space}: pass the env the model was trained on"
        )
    stats = vecnormalize_path(path)
    train_env = None
    if stats.exists():  # the model was trained on normalised observations: evaluate it on the same
        try:
            train_env = VecNormalize.load(str(stats), env)
        except Exception as exc:
            env.close()
            raise CliError(f"cannot load the VecNormalize statistics {stats}: {type(exc).__name__}: {exc}") from None
        print(f"observations normalised with {stats}")
    _print_evaluation(model, args.env, args.episodes, args.seed, env_kwargs, train_env)
    env.close()
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    import torch as th

    from sb3_noisy_a3c.experiments import compare
    from sb3_noisy_a3c.presets import get_preset

    check_int("--threads", args.threads)
    check_int("--jobs", args.jobs, minimum=0)
    check_int("-n/--timesteps", args.timesteps)
    check_int("--eval-episodes", args.eval_episodes)
    for seed in args.seeds:
        check_int("--seeds", seed, minimum=0)
    for name in (args.baseline, args.candidate):
        get_preset(name)
    check_env_id(args.env)
    th.set_num_threads(args.threads)
    runs = 2 * len(args.seeds)
    jobs = min(runs, args.jobs or max(1, (os.cpu_count() or 1) // args.threads))
    rounds = -(-runs // jobs)
    # a 100k-step CartPole-v0 run took about 25 s beside another on 2 cores (docs/guides/runtimes.md), plus the
    # processes' start-up
    per_run = 25.0 * (args.timesteps or 100_000) / 100_000
    print(
        f"Training {args.candidate} and {args.baseline} on {args.env}, seeds {' '.join(map(str, args.seeds))}: {runs} runs "
        f"in {jobs} process(es) of {args.threads} torch thread(s)"
        + (
            f"; a CartPole-v0 run of {args.timesteps or 100_000:,} steps takes about {per_run:.0f} s beside another, "
            f"so about {per_run * rounds + 20:.0f} s in all on 2 cores"
            if args.env == "CartPole-v0"
            else ""
        ),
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
        jobs=jobs,
        threads=args.threads,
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


def _add_common_env_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--gym-packages",
        nargs="+",
        default=[],
        metavar="MODULE",
        help="modules to import first, which register their envs (as rl-zoo's); robot_envs/... ids need none",
    )
    parser.add_argument(
        "--env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="keyword arguments of the env constructor (gym.make), e.g. max_episode_steps:100; not for ALE games",
    )


def _add_compare_parser(sub: argparse._SubParsersAction[_Parser]) -> None:
    """
    ``noisy-a3c compare``: two presets over seeds (Table III).

    :param sub: The subcommands of ``noisy-a3c``
    """
    compare = sub.add_parser("compare", help="train two presets over seeds, print Table III and write a plot")
    compare.add_argument("--env", default="CartPole-v0", help="Gymnasium id (default: CartPole-v0, the paper's)")
    compare.add_argument("--baseline", default="a3c", choices=list(ALL_PRESETS), help="preset of the baseline (default: a3c)")
    compare.add_argument(
        "--candidate",
        default=RECOMMENDED_PRESET,
        choices=list(ALL_PRESETS),
        help=f"preset of the candidate (default: {RECOMMENDED_PRESET}, the recommended one; the paper's: improved-indep)",
    )
    compare.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=[100, 101, 102, 103, 104],
        help="seeds (default: 100-104, held out from the hyperparameter tuning)",
    )
    compare.add_argument(
        "--threads", "--num-threads", type=int, default=1, help="torch threads of each run (default 1, fastest for small MLPs)"
    )
    compare.add_argument(
        "--jobs",
        "-j",
        type=int,
        default=0,
        help="runs trained at once, each in its own process (default 0: one per core / threads)",
    )
    compare.add_argument(
        "-n", "--timesteps", "--n-timesteps", type=int, default=None, help="env steps per run (default: the YAML's)"
    )
    compare.add_argument("--eval-episodes", type=int, default=20, help="final evaluation episodes per run (default 20)")
    compare.add_argument("--out", "-f", "--log-folder", default="noisy_a3c_results", help="output folder")
    compare.add_argument("--conf-file", "-conf", default=None, help="rl-zoo YAML hyperparameter file")
    compare.set_defaults(func=cmd_compare)


def _add_train_parser(sub: argparse._SubParsersAction[_Parser]) -> None:
    """
    ``noisy-a3c train``: what to train and how (its output options: :func:`_add_train_output_options`).

    :param sub: The subcommands of ``noisy-a3c``
    """
    train = sub.add_parser("train", help="train one model and save it")
    train.add_argument("--env", required=True, help="Gymnasium id, e.g. CartPole-v0 or robot_envs/CupHandover-v0")
    train.add_argument("--algo", default="noisy_a3c", choices=list(ALGOS), help="algorithm (default: noisy_a3c)")
    train.add_argument(
        "--preset",
        default=None,
        choices=list(ALL_PRESETS),
        help=f"variant (noisy_a3c only; default: none, the YAML block as it is; recommended: {RECOMMENDED_PRESET})",
    )
    train.add_argument(
        "-n",
        "--n-timesteps",
        "--timesteps",
        dest="timesteps",
        type=int,
        default=None,
        metavar="N",
        help="env steps, >= 1 (default: the YAML's n_timesteps)",
    )
    train.add_argument("--seed", type=int, default=0, help="random seed, >= 0 (default 0)")
    train.add_argument("--n-envs", type=int, default=None, help="parallel envs, >= 1 (default: the YAML's n_envs)")
    train.add_argument(
        "--n-workers", type=int, default=None, help="learner processes, >= 1 (under torchrun: the number of processes)"
    )
    train.add_argument(
        "--update",
        default=None,
        choices=["averaged", "async"],
        help="how the learners combine their gradients with --n-workers > 1 (default averaged; async: noisy_a3c only)",
    )
    train.add_argument(
        "--vec-env", default="dummy", choices=["dummy", "subproc"], help="VecEnv type (default dummy; ALE: C++ env)"
    )
    train.add_argument(
        "--device", default=None, help="torch device: auto, cpu, cuda, cuda:0, ... (default: the algorithm's, auto)"
    )
    train.add_argument("-tb", "--tensorboard-log", default=None, help="TensorBoard log folder (default: none)")
    train.add_argument("--conf-file", "-conf", default=None, help="rl-zoo YAML hyperparameter file (default: packaged)")
    train.add_argument(
        "-params",
        "--hyperparams",
        dest="hyperparams",
        nargs="*",
        action="extend",
        default=[],
        metavar="KEY:VALUE",
        help="override hyperparameters, rl-zoo's key:value (key=value also accepted), e.g. n_steps:16",
    )
    _add_common_env_options(train)
    train.add_argument(
        "-i", "--trained-agent", default=None, help="saved model (.zip) to continue training (its own hyperparameters)"
    )
    _add_train_output_options(train)
    train.set_defaults(func=cmd_train)


def _add_train_output_options(train: argparse.ArgumentParser) -> None:
    """
    ``train``'s options for what it writes: the model's path, evaluations, checkpoints, logs and threads.

    :param train: The ``train`` parser
    """
    train.add_argument(
        "-f", "--log-folder", default="logs", help="folder of the saved model, LOG_FOLDER/ALGO/ENV_SEED.zip (default logs)"
    )
    train.add_argument("--output", default=None, help="model path instead (default LOG_FOLDER/ALGO/ENV_SEED.zip)")
    train.add_argument(
        "--eval-freq",
        type=int,
        default=-1,
        help="evaluate every N env steps during training, best model in OUTPUT_eval/ (default -1: off)",
    )
    train.add_argument(
        "--save-freq", type=int, default=-1, help="checkpoint every N env steps into OUTPUT_checkpoints/ (default -1: off)"
    )
    train.add_argument(
        "--eval-episodes",
        type=int,
        default=None,
        help="episodes of each evaluation and of the closing one, 0 for no closing evaluation "
        "(default 10; for the robot envs, whose episodes take up to a minute each, 1 during training and no closing one)",
    )
    train.add_argument("--log-interval", type=int, default=-1, help="log every N updates (default -1: the algorithm's)")
    train.add_argument("--num-threads", type=int, default=-1, help="torch threads (default -1: torch's)")
    train.add_argument("--no-progress-bar", action="store_true", help="no progress bar")
    train.add_argument("--verbose", type=int, default=0, choices=[0, 1, 2], help="SB3's verbosity (default 0)")


def _add_zoo_parser(sub: argparse._SubParsersAction[_Parser]) -> None:
    """
    ``noisy-a3c zoo``: rl_zoo3's scripts with the package's algorithms.

    :param sub: The subcommands of ``noisy-a3c``
    """
    zoo = sub.add_parser(
        "zoo", help="run rl_zoo3's train, enjoy, optimize, record-video or push-to-hub with noisy_a3c and noisy_ppo"
    )
    zoo.add_argument(
        "zoo_command",
        choices=[*ZOO_COMMANDS, *ZOO_ALIASES],
        metavar="{" + ",".join(ZOO_COMMANDS) + "}",
        help="rl_zoo3 script to run (optimize: train -optimize)",
    )
    zoo.add_argument("zoo_args", nargs=argparse.REMAINDER, help="rl_zoo3's own flags (--env, -n, --seed, -f, ...)")
    zoo.set_defaults(func=cmd_zoo)


def _add_eval_parser(sub: argparse._SubParsersAction[_Parser]) -> None:
    """
    ``noisy-a3c eval``: evaluate a saved model.

    :param sub: The subcommands of ``noisy-a3c``
    """
    ev = sub.add_parser("eval", help="evaluate a saved model")
    ev.add_argument("path", help="saved model (.zip)")
    ev.add_argument("--env", required=True, help="Gymnasium id, e.g. CartPole-v0 or robot_envs/CupHandover-v0")
    ev.add_argument(
        "--algo", default="auto", choices=["auto", *ALGOS], help="auto (default: detected from the save) or the algorithm"
    )
    ev.add_argument("--episodes", "--eval-episodes", type=int, default=10, help="episodes, >= 1 (default 10)")
    ev.add_argument("--seed", type=int, default=0, help="seed of the evaluation env, >= 0 (default 0)")
    ev.add_argument("--device", default="cpu", help="torch device (default cpu)")
    _add_common_env_options(ev)
    ev.set_defaults(func=cmd_eval)


def build_parser() -> argparse.ArgumentParser:
    """The ``noisy-a3c`` argument parser (its options follow rl_zoo3's ``train.py`` where they do the same job)."""
    parser = _Parser(
        prog="noisy-a3c",
        description="NoisyA3C for Stable-Baselines3. Without a command: compare the recommended preset "
        f"({RECOMMENDED_PRESET}) with standard A3C on CartPole-v0 (Table III).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="{compare,train,eval,zoo}")

    _add_compare_parser(sub)
    _add_train_parser(sub)
    _add_zoo_parser(sub)
    _add_eval_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``noisy-a3c``; returns the exit status."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    # The paper's benchmark is CartPole-v0; gymnasium warns on every make() that v1 exists
    warnings.filterwarnings("ignore", message=r".*The environment CartPole-v0 is out of date.*")
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            args = parser.parse_args(["compare", *(argv or [])])
            print(MAIN_JOB_HINT, flush=True)
    except SystemExit as exc:  # --help, --version, a usage error (already printed)
        return exc.code if isinstance(exc.code, int) else 2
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
