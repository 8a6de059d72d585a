"""The Atari update cycle's speed-up candidates, measured one change at a time on NoisyA3C's training.

Three measurements (``docs/benchmarks.md``, "Candidates measured one by one"), on PongNoFrameskip-v4 with the
packaged ``atari`` block and the recommended preset, 16 envs x 5 steps:

- ``graph``: the network's work of one cycle as the package does it (the overlapped rollout's ten no-grad forward
  passes of 8 observations at one thread, then the update's forward-backward pass on all 80) against keeping the
  rollout's graphs and back-propagating through them (the update skips its forward pass);
- ``optimizer``: SB3's ``RMSpropTFLike.step`` against a foreach form of the same maths (checked equal here);
- ``rollout``: training agent steps/s with the overlapped rollout and with SB3's sequential one, each with
  OpenMP's default (spinning) and passive waiting (``OMP_WAIT_POLICY=PASSIVE``, which must be set before torch is
  imported, so each runs in a child process), interleaved over ``--rounds``::

    python -m benchmarks.atari_ablation                  # all three, 3 rounds
    python -m benchmarks.atari_ablation --only rollout --rounds 5

Writes benchmarks/results/atari_ablation.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

from benchmarks.core import results_dir, run_json_child
from benchmarks.core.markdown import how_it_was_run
from benchmarks.core.timing import clocked, timed_ms

RESULTS_DIR = results_dir()
ENV_ID = "PongNoFrameskip-v4"
N_ENVS, N_STEPS = 16, 5
ROLLOUTS = {
    "overlapped": {"pipeline": True, "passive": False},
    "overlapped, passive waits": {"pipeline": True, "passive": True},
    "sequential": {"pipeline": False, "passive": False},
    "sequential, passive waits": {"pipeline": False, "passive": True},
}


def _model(seed: int = 0) -> Any:
    from sb3_noisy_a3c.experiments import build_model
    from sb3_noisy_a3c.presets import RECOMMENDED_PRESET

    model, _ = build_model(ENV_ID, RECOMMENDED_PRESET, seed, overrides={"n_steps": N_STEPS}, n_envs=N_ENVS)
    return model


def measure_graph(repeats: int = 15) -> dict[str, float]:
    """ms of network work per cycle: the package's (no-grad rollout, then forward-backward) and graph reuse."""
    import numpy as np
    import torch as th

    model = _model()
    policy = model.policy
    rng = np.random.default_rng(0)
    space = model.observation_space
    half = N_ENVS // 2
    obs = [th.as_tensor(np.stack([space.sample() for _ in range(half)])) for _ in range(2 * N_STEPS)]
    acts = [th.as_tensor(rng.integers(int(model.action_space.n), size=half)) for _ in range(2 * N_STEPS)]
    all_obs, all_acts = th.cat(obs), th.cat(acts)
    threads = th.get_num_threads()
    policy.set_training_mode(True)

    def backward(values: th.Tensor, log_prob: th.Tensor, entropy: th.Tensor) -> None:
        loss = -log_prob.mean() + 0.25 * values.pow(2).mean() - 0.01 * entropy.mean()
        policy.optimizer.zero_grad()
        loss.backward()

    def package() -> None:
        th.set_num_threads(max(1, threads // 2))
        with th.no_grad():
            for o in obs:
                policy(o)
        th.set_num_threads(threads)
        backward(*policy.evaluate_actions(all_obs, all_acts))

    def reuse() -> None:
        th.set_num_threads(max(1, threads // 2))
        outs = [policy.evaluate_actions(o, a) for o, a in zip(obs, acts, strict=True)]
        th.set_num_threads(threads)
        backward(*(th.cat([out[i] for out in outs]) for i in range(3)))

    return {"package_ms": timed_ms(package, repeats), "graph_reuse_ms": timed_ms(reuse, repeats)}


def foreach_rmsprop_tf_like_step(optimizer: Any) -> None:
    """``RMSpropTFLike.step`` (no momentum, not centred, no weight decay: rl-zoo's Atari settings) in foreach form."""
    import torch as th

    for group in optimizer.param_groups:
        assert group["momentum"] == 0 and not group["centered"] and group["weight_decay"] == 0
        params = [p for p in group["params"] if p.grad is not None]
        grads = [p.grad for p in params]
        for p in params:
            state = optimizer.state[p]
            if len(state) == 0:
                state["step"] = 0
                state["square_avg"] = th.ones_like(p, memory_format=th.preserve_format)
            state["step"] += 1
        square_avgs = [optimizer.state[p]["square_avg"] for p in params]
        alpha = group["alpha"]
        th._foreach_mul_(square_avgs, alpha)
        th._foreach_addcmul_(square_avgs, grads, grads, value=1 - alpha)
        avg = th._foreach_add(square_avgs, group["eps"])
        th._foreach_sqrt_(avg)
        th._foreach_addcdiv_(params, grads, avg, value=-group["lr"])


def measure_optimizer(repeats: int = 100, params: list[Any] | None = None) -> dict[str, Any]:
    """
    ms per step of SB3's RMSpropTFLike and of its foreach form, and whether they agree after 3 steps.

    :param repeats: Timed steps of each
    :param params: The parameters to step (default: the Atari policy's)
    """
    import torch as th
    from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike

    params = list(_model().policy.parameters()) if params is None else params
    twins = [p.detach().clone() for p in params]
    for p, q in zip(params, twins, strict=True):
        p.grad = th.randn_like(p)
        q.grad = p.grad.clone()
    loop = RMSpropTFLike(params, lr=7e-4, alpha=0.99, eps=1e-5)
    foreach = RMSpropTFLike(twins, lr=7e-4, alpha=0.99, eps=1e-5)
    with th.no_grad():
        for _ in range(3):
            loop.step()
            foreach_rmsprop_tf_like_step(foreach)
        equal = all(th.equal(p, q) for p, q in zip(params, twins, strict=True))
        loop_ms = timed_ms(loop.step, repeats)
        foreach_ms = timed_ms(lambda: foreach_rmsprop_tf_like_step(foreach), repeats)
    return {"loop_ms": loop_ms, "foreach_ms": foreach_ms, "equal_after_3_steps": equal}


def measure_rollout(pipeline: bool, steps: int = 16_000, warmup: int = 4_000) -> dict[str, Any]:
    """Training agent steps/s (one learner) with the overlapped or the sequential rollout; ms per cycle."""
    model = _model()
    model.pipeline = pipeline
    model.learn(warmup)
    clock = {"train": 0.0, "collect_rollouts": 0.0}
    model.train = clocked(model.train, clock, "train")
    model.collect_rollouts = clocked(model.collect_rollouts, clock, "collect_rollouts")
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    wall = time.perf_counter() - start
    cycles = steps / (N_ENVS * N_STEPS)
    return {
        "steps_per_s": steps / wall,
        "update_ms": clock["train"] / cycles * 1000,
        "rollout_ms": clock["collect_rollouts"] / cycles * 1000,
    }


def _child(name: str) -> dict[str, Any]:
    """:func:`measure_rollout` of a rollout of :data:`ROLLOUTS` in a fresh process, with its OpenMP wait policy."""
    # a policy of this process's environment is not passed on: the other rows wait as OpenMP does by default
    os.environ.pop("OMP_WAIT_POLICY", None)
    env = {"OMP_WAIT_POLICY": "PASSIVE"} if ROLLOUTS[name]["passive"] else None
    args = ["-m", "benchmarks.atari_ablation", "--child", name]
    result: dict[str, Any] = run_json_child(args, env, what=f"rollout {name!r}")
    return result


def format_report(result: dict[str, Any]) -> str:
    import numpy as np

    lines = [f"Speed-up candidates of NoisyA3C's Atari update cycle ({ENV_ID}, {N_ENVS} envs x {N_STEPS} steps)", ""]
    if "graph" in result:
        g = result["graph"]
        lines += [
            f"- network work per cycle: the package's {g['package_ms']:.1f} ms; back-propagating through the "
            f"rollout's own forward passes {g['graph_reuse_ms']:.1f} ms",
        ]
    if "optimizer" in result:
        o = result["optimizer"]
        lines += [
            f"- RMSpropTFLike step: SB3's loop {o['loop_ms']:.2f} ms, foreach form {o['foreach_ms']:.2f} ms "
            f"(equal after 3 steps: {o['equal_after_3_steps']})",
        ]
    if "rollout" in result:
        lines += [
            "",
            "| rollout | agent steps/s, median [each round] | update ms/cycle | rollout ms/cycle |",
            "|---|---|---|---|",
        ]
        for name, rows in result["rollout"].items():
            rates = [r["steps_per_s"] for r in rows]
            lines.append(
                f"| {name} | {np.median(rates):.0f} [{', '.join(f'{x:.0f}' for x in rates)}] | "
                f"{np.median([r['update_ms'] for r in rows]):.1f} | {np.median([r['rollout_ms'] for r in rows]):.1f} |"
            )
    return "\n".join(lines)


def main() -> None:
    from sb3_noisy_a3c.common.provenance import provenance

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--only", nargs="+", choices=("graph", "optimizer", "rollout"), default=["graph", "optimizer", "rollout"]
    )
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", type=Path, default=RESULTS_DIR / "atari_ablation")
    parser.add_argument("--child", choices=tuple(ROLLOUTS), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure_rollout(bool(ROLLOUTS[args.child]["pipeline"]))))
        return
    if args.rounds < 1:
        parser.error(f"--rounds must be at least 1, got {args.rounds}")
    result: dict[str, Any] = {}
    if "graph" in args.only:
        result["graph"] = measure_graph()
    if "optimizer" in args.only:
        result["optimizer"] = measure_optimizer()
    if "rollout" in args.only:
        result["rollout"] = {name: [] for name in ROLLOUTS}
        for _ in range(args.rounds):
            for name in ROLLOUTS:
                result["rollout"][name].append(_child(name))
                print(name, json.dumps(result["rollout"][name][-1]), flush=True)
    info = provenance()
    report = format_report(result)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps({"provenance": info, **result}, indent=2))
    args.out.with_suffix(".md").write_text(f"{report}\n\n{how_it_was_run(info)}")
    print(report)


if __name__ == "__main__":
    main()
