"""Atari training throughput: NoisyA3C on the C++ vector env against SB3 A2C on SB3's pipeline, and the ceiling.

Both train the same game with the same number of envs and rollout length, in one run, each in a fresh child
process (so that peak memory and torch state are its own), in ``--rounds`` interleaved rounds (A, B, A, B, ...:
this machine's speed drifts by about 10 % between minutes, so one window each would compare the drift):

- ``sb3-a2c``: SB3 ``A2C("CnnPolicy")`` on ``VecFrameStack(make_atari_env(...), 4)``, rl-zoo's Atari
  settings (RMSpropTFLike, ent 0.01, vf 0.25);
- ``noisy-a3c``: ``NoisyA3C("NoisyCnnPolicy")`` (the recommended preset, one learner) on
  :func:`sb3_noisy_a3c.make_atari_vec_env` with the packaged ``atari`` hyperparameters.

Each trains for ``--warmup`` seconds, then is measured for ``--seconds``: agent steps/s, the share of the
wall-clock spent waiting on the envs, in the rollout's network and bookkeeping ("inference"), and in the
gradient step ("update"), and the peak resident memory of the process.

Each round also measures the **ceiling** of one update cycle (``n_envs x n_steps`` agent steps) in another child:
the network's compute alone (NoisyA3C's policy: ``n_steps`` forward passes of ``n_envs`` observations, then the
forward-backward pass of the update's loss on all of them and the optimizer step, at the thread count used), the
same with the rollout's forward passes as the overlapped rollout runs them (two groups of ``n_envs / 2`` at half
the threads), and the emulators' own time (``n_steps`` steps of the ``n_envs`` games, alone). The report gives the
fraction of each bound that NoisyA3C's training reaches::

    python -m benchmarks.throughput                       # Pong, 16 envs, n_steps 5, 3 rounds of 30 s each
    python -m benchmarks.throughput --env BreakoutNoFrameskip-v4 --seconds 60 --rounds 5
    python -m benchmarks.throughput --style ppo           # PPO-style: SB3 PPO against NoisyPPO, rl-zoo's settings

``--style ppo`` trains ``sb3-ppo`` (SB3's PPO, rl-zoo's Atari settings: 8 envs, n_steps 128, 4 epochs of
minibatches of 256, on SB3's pipeline) against ``noisy-ppo`` (NoisyPPO with the same settings on the package's
vector env).

Both styles also measure the **arithmetic limit**: the FLOPs of one training cycle, counted by torch's
``FlopCounterMode`` on the package's policy (the rollout's forward passes, and the update's forward and backward
passes, ``n_epochs`` times over the rollout for PPO), and the CPU's fp32 peak, a large matmul at the thread count
used. The report gives each candidate's share of that peak: its agent steps/s times the FLOPs per agent step,
over the peak.

Writes benchmarks/results/throughput.{json,md} (``--style ppo``: throughput_ppo.{json,md}).
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from benchmarks.core import fmt, results_dir, run_json_child
from benchmarks.core.markdown import how_it_was_run
from benchmarks.core.timing import clocked, timed_ms
from sb3_noisy_a3c.common.provenance import provenance

RESULTS_DIR = results_dir()
CANDIDATES = ("sb3-a2c", "noisy-a3c", "sb3-ppo", "noisy-ppo")
#: Per update style: its candidates (SB3's first, the baseline of the ratios), envs, steps per env and epochs
STYLES: dict[str, dict[str, Any]] = {
    "a2c": {"candidates": ("sb3-a2c", "noisy-a3c"), "n_envs": 16, "n_steps": 5, "n_epochs": 1},
    "ppo": {"candidates": ("sb3-ppo", "noisy-ppo"), "n_envs": 8, "n_steps": 128, "n_epochs": 4},
}
#: The child that measures the ceiling of one update cycle (not a candidate)
CEILING = "ceiling"
#: The child that counts the FLOPs of one cycle and measures the CPU's peak (not a candidate)
ARITHMETIC = "arithmetic"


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
    if candidate in ("sb3-ppo", "noisy-ppo"):
        # rl-zoo's PPO Atari settings (the atari blocks of its ppo.yml and of the packaged noisy_ppo.yml)
        ppo_kwargs: dict[str, Any] = {"n_steps": n_steps, "n_epochs": 4, "batch_size": 256, "ent_coef": 0.01}
        ppo_kwargs.update(learning_rate=2.5e-4, clip_range=0.1, vf_coef=0.5)
        if candidate == "sb3-ppo":
            from stable_baselines3 import PPO
            from stable_baselines3.common.env_util import make_atari_env
            from stable_baselines3.common.vec_env import VecFrameStack

            timed = TimedVecEnv(VecFrameStack(make_atari_env(env_id, n_envs=n_envs, seed=seed), n_stack=4))
            return PPO("CnnPolicy", timed, seed=seed, **ppo_kwargs)
        from sb3_noisy_a3c import NoisyPPO
        from sb3_noisy_a3c.common.atari import make_atari_vec_env

        env = make_atari_vec_env(env_id, n_envs=n_envs, seed=seed)
        return NoisyPPO("NoisyCnnPolicy", env, seed=seed, **ppo_kwargs)
    if candidate == "noisy-a3c":
        from sb3_noisy_a3c import NoisyA3C
        from sb3_noisy_a3c.common.atari import make_atari_vec_env
        from sb3_noisy_a3c.common.hyperparams import load_hyperparams, split_hyperparams
        from sb3_noisy_a3c.presets import RECOMMENDED_PRESET, get_preset

        _, kwargs = split_hyperparams(load_hyperparams(env_id, atari=True))
        kwargs["n_steps"] = n_steps
        policy, kwargs = get_preset(RECOMMENDED_PRESET).apply("NoisyCnnPolicy", kwargs)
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
    while "wait_seconds" not in vars(env) and hasattr(env, "venv"):  # VecEnvWrapper forwards attribute reads
        env = env.venv  # SB3 may add VecTransposeImage on top of the TimedVecEnv
    if "wait_seconds" not in vars(env):  # the package's env, unwrapped: its pipelined rollout times itself
        env.wait_seconds = 0.0
    clock = {"train": 0.0, "rollout": 0.0}
    model.train = clocked(model.train, clock, "train")
    model.collect_rollouts = clocked(model.collect_rollouts, clock, "rollout")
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


def measure_ceiling(env_id: str, n_envs: int, n_steps: int, seed: int, repeats: int = 20) -> dict[str, Any]:
    """
    The compute of one update cycle of NoisyA3C's training, part by part, on a rollout of real frames.

    :param env_id: ALE game id
    :param n_envs: Games stepped together
    :param n_steps: Steps per game per update
    :param seed: Seed of the model and the games
    :param repeats: Timed repetitions of each part
    :return: ms per cycle of each part and the thread count
    """
    import numpy as np
    import torch
    import torch.nn.functional as F

    model = _build("noisy-a3c", env_id, n_envs, n_steps, seed)
    policy, env = model.policy, model.get_env()
    rng = np.random.default_rng(seed)
    n_actions = int(env.action_space.n)
    obs, frames, actions = env.reset(), [], []
    for _ in range(n_steps):  # a rollout's observations, from random play
        frames.append(obs)
        actions.append(rng.integers(n_actions, size=n_envs))
        obs = env.step(actions[-1])[0]
    batch = torch.as_tensor(np.concatenate(frames))
    taken = torch.as_tensor(np.concatenate(actions)).long()
    advantages, returns = torch.randn(len(batch)), torch.randn(len(batch))
    threads = torch.get_num_threads()
    half = n_envs // 2

    def rollout_forwards() -> None:
        policy.set_training_mode(False)  # as the rollout acts
        with torch.no_grad():
            for f in frames:
                policy(torch.as_tensor(f))

    def rollout_forwards_overlapped() -> None:  # as the overlapped rollout runs them (a3c/pipeline.py)
        policy.set_training_mode(False)
        torch.set_num_threads(max(1, threads // 2))
        try:
            with torch.no_grad():
                for f in frames:
                    policy(torch.as_tensor(f[:half]))
                    policy(torch.as_tensor(f[half:]))
        finally:
            torch.set_num_threads(threads)

    def update() -> None:  # Eq. (15)'s terms, the backward pass and the optimizer's step
        policy.set_training_mode(True)
        values, log_prob, entropy = policy.evaluate_actions(batch, taken)
        loss = -(advantages * log_prob).mean() - model.ent_coef * entropy.mean()
        loss = loss + model.vf_coef * F.mse_loss(returns, values.flatten())
        policy.optimizer.zero_grad()
        loss.backward()
        policy.optimizer.step()

    def emulators() -> None:
        for a in actions:
            env.step(a)

    result = {
        "candidate": CEILING,
        "rollout_forwards_ms": timed_ms(rollout_forwards, repeats),
        "rollout_forwards_overlapped_ms": timed_ms(rollout_forwards_overlapped, repeats),
        "update_ms": timed_ms(update, repeats),
        "emulators_ms": timed_ms(emulators, repeats),
        "agent_steps_per_cycle": n_envs * n_steps,
        "torch_threads": threads,
    }
    env.close()
    return result


def measure_arithmetic(env_id: str, style: str, n_envs: int, n_steps: int, seed: int, peak_size: int = 2048) -> dict[str, Any]:
    """
    FLOPs of one training cycle of the package's policy, counted by torch's ``FlopCounterMode``, and the CPU's
    fp32 peak (a ``peak_size`` square matmul, 20 times, at the thread count used).

    :param env_id: ALE game id
    :param style: ``"a2c"`` (one forward-backward pass over the rollout) or ``"ppo"`` (``n_epochs`` of them)
    :param n_envs: Games stepped together
    :param n_steps: Steps per game per update
    :param seed: Seed of the model
    :param peak_size: Side of the matrices of the peak's matmul
    :return: FLOPs per agent step (rollout, update, total), the peak in GFLOP/s and the thread count
    """
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    candidate = STYLES[style]["candidates"][1]
    model = _build(candidate, env_id, n_envs, n_steps, seed)
    policy, env = model.policy, model.get_env()
    obs = torch.as_tensor(env.reset())
    actions = torch.zeros(len(obs), dtype=torch.long)
    policy.set_training_mode(False)
    with FlopCounterMode(display=False) as rollout, torch.no_grad():
        policy(obs)
    policy.set_training_mode(True)
    with FlopCounterMode(display=False) as update:
        values, log_prob, entropy = policy.evaluate_actions(obs, actions)
        (values.sum() + log_prob.sum() + entropy.sum()).backward()
    env.close()
    epochs = STYLES[style]["n_epochs"]
    per_step = {"rollout": rollout.get_total_flops() / len(obs), "update": epochs * update.get_total_flops() / len(obs)}
    a, b = torch.randn(peak_size, peak_size), torch.randn(peak_size, peak_size)
    for _ in range(3):
        a @ b
    start = time.perf_counter()
    for _ in range(20):
        a @ b
    peak = 20 * 2 * peak_size**3 / (time.perf_counter() - start) / 1e9
    return {
        "candidate": ARITHMETIC,
        "flops_per_step": {**per_step, "total": per_step["rollout"] + per_step["update"]},
        "peak_gflops": peak,
        "torch_threads": torch.get_num_threads(),
    }


def bounds(ceiling: dict[str, Any]) -> dict[str, float]:
    """Agent steps/s of each bound of a :func:`measure_ceiling` record."""
    steps, update = ceiling["agent_steps_per_cycle"], ceiling["update_ms"]
    return {
        "network": 1000 * steps / (ceiling["rollout_forwards_ms"] + update),
        "network_overlapped": 1000 * steps / (ceiling["rollout_forwards_overlapped_ms"] + update),
        "network_and_emulators": 1000 * steps / (ceiling["rollout_forwards_ms"] + update + ceiling["emulators_ms"]),
    }


def _child(candidate: str, args: argparse.Namespace) -> dict[str, Any]:
    """One measurement of ``candidate`` (a candidate, the ceiling or the arithmetic) in a fresh process."""
    command = ["-m", "benchmarks.throughput", "--child", candidate, "--env", args.env]
    command += ["--n-envs", str(args.n_envs), "--n-steps", str(args.n_steps), "--seed", str(args.seed)]
    command += ["--warmup", str(args.warmup), "--seconds", str(args.seconds), "--style", args.style]
    result: dict[str, Any] = run_json_child(command, what=candidate)
    return result


def summarise(results: list[dict[str, Any]]) -> dict[str, Any]:
    """Per candidate the median (and range) over rounds; the ceiling's median parts and bounds."""
    import numpy as np

    out: dict[str, Any] = {}
    for name in dict.fromkeys(r["candidate"] for r in results if r["candidate"] not in (CEILING, ARITHMETIC)):
        rows = [r for r in results if r["candidate"] == name]
        rates = [r["steps_per_s"] for r in rows]
        out[name] = {
            "steps_per_s": float(np.median(rates)),
            "range": [min(rates), max(rates)],
            "rounds": len(rows),
            **{k: float(np.median([r[k] for r in rows])) for k in ("share_env", "share_inference", "share_update")},
            "peak_rss_mib": max(r["peak_rss_mib"] for r in rows),
        }
    counted = [r for r in results if r["candidate"] == ARITHMETIC]
    if counted:
        peak = float(np.median([r["peak_gflops"] for r in counted]))
        flops = counted[0]["flops_per_step"]["total"]
        out[ARITHMETIC] = {
            **counted[0],
            "peak_gflops": peak,
            "peak_range": [min(r["peak_gflops"] for r in counted), max(r["peak_gflops"] for r in counted)],
        }
        out[ARITHMETIC]["limit_steps_per_s"] = peak * 1e9 / flops
        for name in [n for n in out if n != ARITHMETIC]:
            out[name]["share_of_peak"] = out[name]["steps_per_s"] * flops / (peak * 1e9)
    ceilings = [r for r in results if r["candidate"] == CEILING]
    if ceilings:
        parts = ("rollout_forwards_ms", "rollout_forwards_overlapped_ms", "update_ms", "emulators_ms")
        median = {k: float(np.median([c[k] for c in ceilings])) for k in parts}
        out[CEILING] = {**ceilings[0], **median, "bounds": bounds({**ceilings[0], **median})}
    return out


def format_table(summary: dict[str, Any], env_id: str, n_envs: int, n_steps: int, rounds: int) -> str:
    names = [n for n in summary if n not in (CEILING, ARITHMETIC)]
    base = summary[names[0]]["steps_per_s"]
    lines = [
        f"Training throughput on {env_id}, {n_envs} envs x {n_steps} steps per update, median of {rounds} "
        "interleaved rounds (range in brackets)",
        "",
        f"| candidate | agent steps/s | ratio vs {names[0]} | env frames/s | env | inference | update | share of peak "
        "| peak RSS |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in names:
        r = summary[name]
        low, high = r["range"]
        share = fmt(r.get("share_of_peak"), ".0%")
        lines.append(
            f"| {name} | {r['steps_per_s']:.0f} [{low:.0f}, {high:.0f}] | {r['steps_per_s'] / base:.2f} | "
            f"{4 * r['steps_per_s']:.0f} | {r['share_env']:.0%} | {r['share_inference']:.0%} | {r['share_update']:.0%} | "
            f"{share} | {r['peak_rss_mib']:.0f} MiB |"
        )
    lines += [
        "",
        "env / inference / update: shares of the measured wall-clock spent waiting on the envs' step, in the",
        "rollout's forward passes and bookkeeping, and in the gradient step. Env frames/s counts 4 emulator",
        "frames per agent step (frame skip).",
    ]
    if ARITHMETIC in summary:
        a = summary[ARITHMETIC]
        f, low_high = a["flops_per_step"], a["peak_range"]
        lines += [
            "",
            f"Arithmetic limit: one agent step costs {f['total'] / 1e6:.0f} MFLOP of the package's policy (rollout "
            f"forward {f['rollout'] / 1e6:.1f}, update {f['update'] / 1e6:.1f}: forward and backward passes, counted by "
            f"torch's FlopCounterMode); the CPU's fp32 peak, a 2048 x 2048 matmul at {a['torch_threads']} threads, is "
            f"{a['peak_gflops']:.0f} GFLOP/s [{low_high[0]:.0f}, {low_high[1]:.0f}], so training at that peak with "
            f"free emulators would reach {a['limit_steps_per_s']:.0f} agent steps/s. Share of peak: a candidate's "
            "agent steps/s times the package policy's FLOPs per step, over the peak.",
        ]
    if CEILING in summary and "noisy-a3c" in summary:
        c, trained = summary[CEILING], summary["noisy-a3c"]["steps_per_s"]
        b, t = c["bounds"], c["torch_threads"]
        rollout, overlapped = c["rollout_forwards_ms"], c["rollout_forwards_overlapped_ms"]
        rows = [
            (
                f"network alone: {n_steps} forward passes of {n_envs} ({t} threads) + update",
                rollout + c["update_ms"],
                b["network"],
            ),
            (
                f"network as the overlapped rollout runs it: {2 * n_steps} forward passes of {n_envs // 2} "
                f"({max(1, t // 2)} thread(s)) + update",
                overlapped + c["update_ms"],
                b["network_overlapped"],
            ),
            (
                "network alone + the emulators alone, one after the other",
                rollout + c["update_ms"] + c["emulators_ms"],
                b["network_and_emulators"],
            ),
        ]
        lines += [
            "",
            f"Ceiling of one update cycle ({c['agent_steps_per_cycle']} agent steps), median of the rounds: rollout "
            f"forward passes {rollout:.1f} ms ({overlapped:.1f} ms overlapped), update (forward-backward and "
            f"optimizer step) {c['update_ms']:.1f} ms, the emulators' {n_steps} steps {c['emulators_ms']:.1f} ms.",
            "",
            "| bound | ms per cycle | agent steps/s | NoisyA3C's training reaches |",
            "|---|---|---|---|",
        ]
        lines += [f"| {name} | {ms:.1f} | {rate:.0f} | {trained / rate:.0%} |" for name, ms, rate in rows]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="PongNoFrameskip-v4")
    parser.add_argument("--style", choices=tuple(STYLES), default="a2c", help="update style (default a2c)")
    parser.add_argument("--n-envs", type=int, default=None, help="default: the style's (a2c 16, ppo 8)")
    parser.add_argument("--n-steps", type=int, default=None, help="default: the style's (a2c 5, ppo 128)")
    parser.add_argument("--seconds", type=float, default=30.0, help="measured window per candidate and round")
    parser.add_argument("--warmup", type=float, default=10.0, help="seconds of training before the window")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds of every candidate and the ceiling")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--candidates", nargs="+", default=None, choices=CANDIDATES, help="default: the style's")
    parser.add_argument("--no-ceiling", action="store_true", help="skip the ceiling's and the arithmetic's measurement")
    parser.add_argument("--out", type=Path, default=None, help="default: results/throughput (ppo: throughput_ppo)")
    parser.add_argument("--child", choices=(*CANDIDATES, CEILING, ARITHMETIC), help=argparse.SUPPRESS)
    args = parser.parse_args()
    style = STYLES[args.style]
    args.n_envs = style["n_envs"] if args.n_envs is None else args.n_envs
    args.n_steps = style["n_steps"] if args.n_steps is None else args.n_steps
    args.candidates = list(style["candidates"]) if args.candidates is None else args.candidates
    if args.out is None:
        args.out = RESULTS_DIR / ("throughput" if args.style == "a2c" else f"throughput_{args.style}")
    if args.n_envs < 2 or args.n_envs % 2 or args.n_steps < 1 or args.rounds < 1:
        parser.error(
            f"--n-envs must be even and at least 2 (the rollout steps two groups), --n-steps and --rounds at least 1; "
            f"got {args.n_envs}, {args.n_steps}, {args.rounds}"
        )
    if args.child == ARITHMETIC:
        print(json.dumps(measure_arithmetic(args.env, args.style, args.n_envs, args.n_steps, args.seed)))
        return
    if args.child == CEILING:
        print(json.dumps(measure_ceiling(args.env, args.n_envs, args.n_steps, args.seed)))
        return
    if args.child:
        result = measure(args.child, args.env, args.n_envs, args.n_steps, args.warmup, args.seconds, args.seed)
        print(json.dumps(result))
        return
    results = []
    # the ceiling's parts are NoisyA3C's update cycle; the arithmetic limit is counted for both styles
    extra = [] if args.no_ceiling else ([CEILING] if args.style == "a2c" else []) + [ARITHMETIC]
    children = [*args.candidates, *extra]
    for round_ in range(args.rounds):
        for candidate in children:
            results.append({**_child(candidate, args), "round": round_})
            print(json.dumps(results[-1]), flush=True)
    summary = summarise(results)
    table = format_table(summary, args.env, args.n_envs, args.n_steps, args.rounds)
    info = provenance()
    settings = {k: getattr(args, k) for k in ("env", "style", "n_envs", "n_steps", "seconds", "warmup", "rounds", "seed")}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(
        json.dumps({"provenance": info, "settings": settings, "summary": summary, "results": results}, indent=2)
    )
    args.out.with_suffix(".md").write_text(f"{table}\n\n{how_it_was_run(info)}")
    print(table)


if __name__ == "__main__":
    main()
