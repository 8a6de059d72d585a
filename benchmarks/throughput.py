"""Atari training throughput: NoisyA3C on the C++ vector env against SB3 A2C on SB3's pipeline.

Both train the same game with the same number of envs and rollout length, back to back in one run,
each in a fresh child process (so that peak memory and torch state are its own):

- ``sb3-a2c``: SB3 ``A2C("CnnPolicy")`` on ``VecFrameStack(make_atari_env(...), 4)``, rl-zoo's Atari
  settings (RMSpropTFLike, ent 0.01, vf 0.25);
- ``noisy-a3c``: ``NoisyA3C("NoisyCnnPolicy")`` (the ``improved-indep`` preset) on
  :func:`sb3_noisy_a3c.make_atari_vec_env` with the packaged ``atari`` hyperparameters.

Each trains for ``--warmup`` seconds, then is measured for ``--seconds``: agent steps/s, the share of the
wall-clock spent waiting on the envs, in the rollout's network and bookkeeping ("inference"), and in the
gradient step ("update"), and the peak resident memory of the process::

    python -m benchmarks.throughput                       # Pong, 16 envs, n_steps 5, 30 s each
    python -m benchmarks.throughput --env BreakoutNoFrameskip-v4 --seconds 60

Writes benchmarks/results/throughput.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown

RESULTS_DIR = Path(__file__).resolve().parent / "results"
CANDIDATES = ("sb3-a2c", "noisy-a3c")


class TimedVecEnv(VecEnvWrapper):
    """Wall-clock spent inside the wrapped env's step (sending the actions and waiting for the result)."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.wait_seconds = 0.0

    def reset(self) -> Any:
        return self.venv.reset()

    def step_async(self, actions: Any) -> None:
        start = time.perf_counter()
        self.venv.step_async(actions)
        self.wait_seconds += time.perf_counter() - start

    def step_wait(self) -> VecEnvStepReturn:
        start = time.perf_counter()
        result = self.venv.step_wait()
        self.wait_seconds += time.perf_counter() - start
        return result


class _Window(BaseCallback):
    """Stop after the warm-up plus the measured window; mark the window's start and end."""

    def __init__(self, warmup_s: float, seconds: float) -> None:
        super().__init__()
        self.warmup_s, self.seconds = warmup_s, seconds
        self.start = time.perf_counter()
        self.marks: dict[str, tuple[float, int]] = {}
        self.on_window_start: Any = None

    def _on_step(self) -> bool:
        now = time.perf_counter()
        if "start" not in self.marks and now - self.start >= self.warmup_s:
            self.marks["start"] = (now, self.num_timesteps)
            self.on_window_start()
        elif "start" in self.marks and now - self.marks["start"][0] >= self.seconds:
            self.marks["end"] = (now, self.num_timesteps)
            return False
        return True


def _build(candidate: str, env_id: str, n_envs: int, n_steps: int, seed: int) -> Any:
    from sb3_noisy_a3c.common.envs import register_ale

    register_ale()
    if candidate == "sb3-a2c":
        from stable_baselines3 import A2C
        from stable_baselines3.common.env_util import make_atari_env
        from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike
        from stable_baselines3.common.vec_env import VecFrameStack

        timed = TimedVecEnv(VecFrameStack(make_atari_env(env_id, n_envs=n_envs, seed=seed), n_stack=4))
        policy_kwargs = {"optimizer_class": RMSpropTFLike, "optimizer_kwargs": {"eps": 1e-5}}
        return A2C("CnnPolicy", timed, n_steps=n_steps, ent_coef=0.01, vf_coef=0.25, policy_kwargs=policy_kwargs, seed=seed)
    if candidate == "noisy-a3c":
        from sb3_noisy_a3c import NoisyA3C
        from sb3_noisy_a3c.common.atari import make_atari_vec_env
        from sb3_noisy_a3c.common.hyperparams import load_hyperparams, split_hyperparams
        from sb3_noisy_a3c.presets import get_preset

        _, kwargs = split_hyperparams(load_hyperparams(env_id, atari=True))
        kwargs["n_steps"] = n_steps
        policy, kwargs = get_preset("improved-indep").apply("NoisyCnnPolicy", kwargs)
        # not wrapped: the pipelined rollout needs the env itself; it counts its own waiting time
        env = make_atari_vec_env(env_id, n_envs=n_envs, seed=seed)
        return NoisyA3C(policy, env, seed=seed, **kwargs)
    raise ValueError(f"Unknown candidate {candidate!r}; accepted: {', '.join(CANDIDATES)}")


def measure(
    candidate: str, env_id: str, n_envs: int, n_steps: int, warmup_s: float, seconds: float, seed: int
) -> dict[str, Any]:
    """Train ``candidate`` for the warm-up plus the window and report the window's figures."""
    import torch

    model = _build(candidate, env_id, n_envs, n_steps, seed)
    env: Any = model.get_env()
    while "wait_seconds" not in vars(env):  # not hasattr: VecEnvWrapper forwards attribute reads
        env = env.venv  # SB3 may add VecTransposeImage on top of the TimedVecEnv
    clock = {"train": 0.0, "rollout": 0.0}

    def timed(name: str, method: Any) -> Any:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                clock[name] += time.perf_counter() - start

        return wrapper

    model.train = timed("train", model.train)
    model.collect_rollouts = timed("rollout", model.collect_rollouts)
    window = _Window(warmup_s, seconds)

    def reset_clocks() -> None:
        # called from inside a rollout: the rollout clock restarts from the window's start
        env.wait_seconds = 0.0
        clock["train"] = 0.0
        clock["rollout"] = -(time.perf_counter() - rollout_started[0])

    rollout_started = [0.0]
    collect = model.collect_rollouts

    def collect_marked(*args: Any, **kwargs: Any) -> Any:
        rollout_started[0] = time.perf_counter()
        return collect(*args, **kwargs)

    model.collect_rollouts = collect_marked
    window.on_window_start = reset_clocks
    model.learn(10**9, callback=window)
    (t0, n0), (t1, n1) = window.marks["start"], window.marks["end"]
    wall = t1 - t0
    rollout = clock["rollout"] - (time.perf_counter() - t1)  # the last rollout stopped at t1
    env_s = env.wait_seconds
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    model.get_env().close()
    return {
        "candidate": candidate,
        "steps_per_s": (n1 - n0) / wall,
        "window_s": wall,
        "steps": n1 - n0,
        "share_env": env_s / wall,
        "share_inference": max(rollout - env_s, 0.0) / wall,
        "share_update": clock["train"] / wall,
        "peak_rss_mib": peak_kib / 1024,
        "torch_threads": torch.get_num_threads(),
    }


def _child(candidate: str, args: argparse.Namespace) -> dict[str, Any]:
    command = [sys.executable, "-m", "benchmarks.throughput", "--child", candidate, "--env", args.env]
    command += ["--n-envs", str(args.n_envs), "--n-steps", str(args.n_steps), "--seed", str(args.seed)]
    command += ["--warmup", str(args.warmup), "--seconds", str(args.seconds)]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{candidate} failed (exit {done.returncode}):\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def format_table(results: list[dict[str, Any]], env_id: str, n_envs: int, n_steps: int) -> str:
    base = results[0]["steps_per_s"]
    lines = [
        f"Training throughput on {env_id}, {n_envs} envs x {n_steps} steps per update",
        "",
        "| candidate | agent steps/s | ratio vs SB3 A2C | env frames/s | env | inference | update | peak RSS |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['candidate']} | {r['steps_per_s']:.0f} | {r['steps_per_s'] / base:.2f} | {4 * r['steps_per_s']:.0f} | "
            f"{r['share_env']:.0%} | {r['share_inference']:.0%} | {r['share_update']:.0%} | {r['peak_rss_mib']:.0f} MiB |"
        )
    lines += [
        "",
        "env / inference / update: shares of the measured wall-clock spent waiting on the envs' step, in the",
        "rollout's forward passes and bookkeeping, and in the gradient step. Env frames/s counts 4 emulator",
        "frames per agent step (frame skip).",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="PongNoFrameskip-v4")
    parser.add_argument("--n-envs", type=int, default=16)
    parser.add_argument("--n-steps", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=30.0, help="measured window per candidate")
    parser.add_argument("--warmup", type=float, default=10.0, help="seconds of training before the window")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--candidates", nargs="+", default=list(CANDIDATES), choices=CANDIDATES)
    parser.add_argument("--out", type=Path, default=RESULTS_DIR / "throughput")
    parser.add_argument("--child", choices=CANDIDATES, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        result = measure(args.child, args.env, args.n_envs, args.n_steps, args.warmup, args.seconds, args.seed)
        print(json.dumps(result))
        return
    results = []
    for candidate in args.candidates:
        results.append(_child(candidate, args))
        print(json.dumps(results[-1]), flush=True)
    table = format_table(results, args.env, args.n_envs, args.n_steps)
    info = provenance()
    settings = {k: getattr(args, k) for k in ("env", "n_envs", "n_steps", "seconds", "warmup", "seed")}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(
        json.dumps({"provenance": info, "settings": settings, "results": results}, indent=2)
    )
    args.out.with_suffix(".md").write_text(f"{table}\n\n## How it was run\n\n{provenance_markdown(info)}")
    print(table)


if __name__ == "__main__":
    main()
