"""The scripted handover against each operator behaviour: on cue, holding 5 s and 15 s, never letting go, pulling
the cup back, moving it again during the approach.

Paper: Sec. IV (grip at 3 N, Fz-zeroing impedance control, 2 s of zero force, transfer at 2 cm/s). The paper's
let-go rule alone cannot tell an operator who keeps holding from one who let go; the episode's controller also
needs the cup's weight on the wrist and a free 5 mm lift, yields when its carry is held back, and opens when the
operator pulls the cup back. Metrics as in HandoverSim (NVlabs/handover-sim): success, mean accumulated time of
the successful episodes, hand contact, drop, timeout, safety stop; plus time to grasp and peak contact force, and
for ``pull_back`` the delay from the pull to the opening.

    python -m benchmarks.handover_operators --episodes 8            # seeds 2000-2007 per behaviour
    python -m benchmarks.handover_operators --episodes 3 --behaviours never pull_back --moves 1
    python -m benchmarks.handover_operators --behaviours on_cue --grasp fixed --tilt -35 35 --jobs 2 \
        --out benchmarks/results/handover_tilt/fixed   # the fixed side grasp on the scene's full tilt range

Each episode is the full handover (:class:`~robot_envs.episode.EpisodeConfig`'s defaults: perception every 2
ticks, a 120 s limit, success once the cup stands on the target) with ``--moves`` moves of the hand before the
offer (default 0: the hand pauses at a random start, then offers). ``--grasp fixed`` drives the fixed side grasp
along world +x instead of orienting the gripper to the perceived cup (``EpisodeConfig.orient_to_cup``), ``--tilt``
sets the cup's tilt range (default: the episode's, the scene's +-35 degrees). ``--jobs`` runs that many episodes at
once in worker processes. Writes ``OUT/{operators.json,operators.md}`` (default
benchmarks/results/handover_operators), the JSON after every seed.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

from benchmarks.core import fmt, results_dir
from robot_envs.episode import OPERATOR_BEHAVIOURS, EpisodeConfig, HandoverEpisode, check_behaviour
from robot_envs.metrics import TARGETS, behaviour_metrics, episode_row, target_met
from robot_envs.settings import GRASPS, episode_with_moves
from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown
from sb3_noisy_a3c.parallel.pool import worker_pool

RESULTS = results_dir("handover_operators")
SEED = 2000


def run_episode(ep: HandoverEpisode, seed: int, behaviour: str) -> dict[str, Any]:
    """
    One scripted episode.

    :param ep: The episode (reused across seeds)
    :param seed: The episode's seed
    :param behaviour: The operator's behaviour
    """
    t0 = time.perf_counter()
    ep.reset(seed=seed, behaviour=behaviour)
    while not ep.done:
        ep.tick()
    return episode_row(ep, seed, behaviour, time.perf_counter() - t0)


_WORKER: HandoverEpisode | None = None


def _work(job: tuple[EpisodeConfig, int, str]) -> dict[str, Any]:
    # one episode in a worker process; the worker keeps its scene between episodes
    global _WORKER
    config, seed, behaviour = job
    if _WORKER is None:
        os.environ.setdefault("MUJOCO_GL", "egl")
        _WORKER = HandoverEpisode(config)
    return run_episode(_WORKER, seed, behaviour)


def _tilt(result: dict[str, Any]) -> str:
    lo, hi = result.get("tilt_range_deg", (-20.0, 20.0))  # runs written before the field had the old default
    return f"{lo:g} to {hi:g}"


def _grasp_words(grasp: str) -> str:
    if grasp == "oriented":
        return "the gripper oriented to the perceived cup, approaching perpendicular to its axis"
    return "the fixed side grasp along world +x"


def write_report(result: dict[str, Any], out: Path) -> None:
    """
    ``operators.json`` and ``operators.md``.

    :param result: Rows, metrics, settings and provenance
    :param out: The results folder
    """
    out.mkdir(parents=True, exist_ok=True)
    (out / "operators.json").write_text(json.dumps(result, indent=2) + "\n")
    n, seeds = result["episodes_per_behaviour"], result["seeds"]
    lines = [
        "# Cup handover: the scripted controller against each operator behaviour",
        "",
        f"N = {n} seeded episodes per behaviour (seeds {seeds[0]}-{seeds[-1]}, the same for every behaviour), "
        f"the full handover (`EpisodeConfig` defaults, {result['moves']} moves of the hand before the offer, a "
        f"{result['time_limit_s']:g} s limit, the cup tilted within {_tilt(result)} degrees, "
        f"{_grasp_words(result.get('grasp', 'fixed'))}). Success: the cup stands on the target.",
        "",
        "| operator | success | mean accumulated time (s) | hand contact | drop | timeout | safety stop "
        "| time to grasp (s) | peak force, mean / max (N) | pull -> open, max (s) | cup at the end | target met |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, m in result["behaviours"].items():
        holders = ", ".join(f"{k} {v}" for k, v in sorted(m["holder_at_end"].items()))
        lines.append(
            f"| {name} | {m['success_rate']:.0%} | {fmt(m['mean_accumulated_time_s'], '.1f', 'n/a')} "
            f"| {m['hand_contact_any']:.0%} | {m['failure_drop']:.0%} | {m['failure_timeout']:.0%} "
            f"| {m['failure_safety_stop']:.0%} | {fmt(m['time_to_grasp_mean_s'], '.1f', 'n/a')} "
            f"| {m['peak_force_mean_n']:.1f} / {m['peak_force_max_n']:.1f} | {fmt(m['open_delay_max_s'], '.2f', 'n/a')} "
            f"| {holders} | {'yes' if target_met(name, m) else 'no'} |"
        )
    lines += ["", "Targets (and peak force <= 30 N everywhere):", ""]
    lines += [f"- {name}: {TARGETS[name]}" for name in result["behaviours"]]
    lines += [
        "",
        'Hand contact counts any touch of the robot on the operator\'s hand. "cup at the end": who holds it when '
        "the episode ends (both, operator, gripper, neither: on the table or dropped).",
        "",
        "## Provenance",
        "",
        provenance_markdown(result["provenance"]),
    ]
    (out / "operators.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=8, help="seeded episodes per behaviour")
    parser.add_argument("--behaviours", nargs="+", default=list(OPERATOR_BEHAVIOURS), help="operator behaviours")
    parser.add_argument("--moves", type=int, default=0, help="moves of the hand's path before the offer")
    parser.add_argument("--grasp", choices=GRASPS, default="oriented", help="orient the gripper to the cup, or not")
    parser.add_argument("--tilt", type=float, nargs=2, metavar=("MIN", "MAX"), help="the cup's tilt range, degrees")
    parser.add_argument("--jobs", type=int, default=1, help="episodes run at once, in worker processes")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be an integer >= 1, got {args.episodes}")
    if args.jobs < 1:
        parser.error(f"--jobs must be an integer >= 1, got {args.jobs}")
    for name in args.behaviours:
        try:
            check_behaviour(name)
        except ValueError as err:
            parser.error(str(err))
    record = provenance()  # before the run: the code that ran, whatever is edited meanwhile
    try:
        config = episode_with_moves(args.moves, args.grasp, None if args.tilt is None else (args.tilt[0], args.tilt[1]))
    except ValueError as err:
        parser.error(str(err))
    seeds = list(range(SEED, SEED + args.episodes))
    rows: dict[str, list[dict[str, Any]]] = {name: [] for name in args.behaviours}
    result: dict[str, Any] = {
        "episodes_per_behaviour": 0,
        "seeds": seeds,
        "moves": args.moves,
        "time_limit_s": config.scene.horizon / config.scene.control_freq,
        "grasp": args.grasp,
        "tilt_range_deg": list(config.scene.hand.tilt_range_deg),
        "behaviours": {},
        "per_episode": rows,
        "provenance": record,
    }
    # seed by seed (in order, whatever finishes first), so that an interrupted run has every behaviour
    jobs = [(config, seed, name) for seed in seeds for name in args.behaviours]
    pending: dict[int, list[dict[str, Any]]] = {}
    done_seeds = 0

    def collect(row: dict[str, Any]) -> None:
        nonlocal done_seeds
        print(json.dumps({key: row[key] for key in ("behaviour", "seed", "outcome", "peak_force", "wall_s")}), flush=True)
        pending.setdefault(row["seed"], []).append(row)
        while done_seeds < len(seeds) and len(pending.get(seeds[done_seeds], [])) == len(args.behaviours):
            for r in sorted(pending.pop(seeds[done_seeds]), key=lambda r: args.behaviours.index(r["behaviour"])):
                rows[r["behaviour"]].append(r)
            done_seeds += 1
            result["episodes_per_behaviour"] = done_seeds
            result["seeds"] = seeds[:done_seeds]
            result["behaviours"] = {name: behaviour_metrics(r) for name, r in rows.items()}
            write_report(result, args.out)

    if args.jobs == 1:
        ep = HandoverEpisode(config)
        try:
            for _, seed, name in jobs:
                collect(run_episode(ep, seed, name))
        finally:
            ep.close()
    else:
        with worker_pool(args.jobs) as pool:
            for row in pool.imap_unordered(_work, jobs):
                collect(row)
    print((args.out / "operators.md").read_text())


if __name__ == "__main__":
    main()
