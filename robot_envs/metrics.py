"""How a handover episode is judged: HandoverSim's metrics and the targets per operator behaviour.

The metrics are those of HandoverSim (NVlabs/handover-sim): the success rate, the mean accumulated time of the
successful episodes, and the failure rates for hand contact, object drop and timeout (plus the safety stop), to
which the time to grasp and the peak contact force are added; per operator behaviour also any touch of the hand,
the delay from a pull-back to the gripper's opening and who holds the cup at the end.

An ended episode is first reduced to a row of plain values (:func:`outcome_row`, :func:`episode_row`), so that
rows can be stored as JSON and judged again later without the simulator; the metrics are computed from rows.
"""

from __future__ import annotations

import statistics
from typing import TYPE_CHECKING, Any

from robot_envs.episode import Outcome

if TYPE_CHECKING:
    from robot_envs.episode import HandoverEpisode

#: Targets per operator behaviour, as the report words them (:func:`target_met` checks them)
TARGETS: dict[str, str] = {
    "on_cue": "success >= 98 %",
    "hold_5s": "success >= 98 %",
    "hold_15s": "success >= 98 %",
    "never": "0 % drop, 0 % safety stop, ends in a timeout with the cup held (by both or by the operator)",
    "pull_back": "opens within 1 s of the pull, no hand contact",
    "move_again": "success >= 95 %",
}
#: The largest contact force any episode may reach, N (part of every behaviour's target)
PEAK_LIMIT_N = 30.0


def holder(ep: HandoverEpisode) -> str:
    """
    Who holds the cup when the episode ends (ground truth, for the table only).

    :param ep: The ended episode
    :return: ``"both"``, ``"operator"``, ``"gripper"`` or ``"neither"`` (on the table or dropped)
    """
    by_hand, by_gripper = ep.scene.hand_holds_cup, ep.scene.cup_grasped
    return {(True, True): "both", (True, False): "operator", (False, True): "gripper"}.get((by_hand, by_gripper), "neither")


def outcome_row(ep: HandoverEpisode, seed: int, wall: float) -> dict[str, Any]:
    """
    What :func:`handover_metrics` needs of an ended episode: its outcome, times, peak force and cost.

    :param ep: The ended episode
    :param seed: Its seed
    :param wall: Its wall-clock time, seconds
    """
    return {
        "seed": seed,
        "outcome": ep.outcome.value,
        "t": ep.t,
        "time_to_grasp": ep.time_to_grasp,
        "peak_force": ep.peak_force,
        "wall_s": wall,
        "ticks": ep.n_ticks,
    }


def episode_row(ep: HandoverEpisode, seed: int, behaviour: str, wall: float) -> dict[str, Any]:
    """
    What :func:`behaviour_metrics` needs of an ended episode, whoever drove it.

    :param ep: The ended episode
    :param seed: Its seed
    :param behaviour: The operator's behaviour in it
    :param wall: Its wall-clock time, seconds
    """
    delay = None if ep.pull_t is None or ep.hand_back_t is None else ep.hand_back_t - ep.pull_t
    return {
        "seed": seed,
        "behaviour": behaviour,
        "outcome": ep.outcome.value,
        "reason": ep.outcome_reason,
        "t": ep.t,
        "time_to_grasp": ep.time_to_grasp,
        "peak_force": ep.peak_force,
        "hand_contact": ep.hand_contact,
        "pull_t": ep.pull_t,
        "hand_back_t": ep.hand_back_t,
        "open_delay": delay,
        "holder": holder(ep),
        "wall_s": wall,
        "ticks": ep.n_ticks,
    }


def handover_metrics(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """
    HandoverSim's metrics plus the time to grasp and the peak force, over episodes' rows.

    :param rows: At least one row with the keys of :func:`outcome_row` (:func:`episode_row`'s have them too)
    :return: ``episodes``, ``success_rate``, ``mean_accumulated_time_s`` (of the successful episodes; None
        without one), the ``failure_*`` rates, ``time_to_grasp_mean_s`` and ``_median_s`` (None without a grasp),
        ``peak_force_mean_n`` and ``_max_n``, and the cost: ``simulated_s``, ``wall_s``, ``control_ticks_per_s``
    """
    n = len(rows)

    def rate(outcome: Outcome) -> float:
        return sum(r["outcome"] == outcome.value for r in rows) / n

    ok = [r for r in rows if r["outcome"] == Outcome.SUCCESS.value]
    grasps = [r["time_to_grasp"] for r in rows if r["time_to_grasp"] is not None]
    sim_s = sum(r["t"] for r in rows)
    return {
        "episodes": n,
        "success_rate": rate(Outcome.SUCCESS),
        "mean_accumulated_time_s": statistics.fmean(r["t"] for r in ok) if ok else None,
        "failure_hand_contact": rate(Outcome.HAND_CONTACT),
        "failure_drop": rate(Outcome.DROP),
        "failure_timeout": rate(Outcome.TIMEOUT),
        "failure_safety_stop": rate(Outcome.SAFETY_STOP),
        "time_to_grasp_mean_s": statistics.fmean(grasps) if grasps else None,
        "time_to_grasp_median_s": statistics.median(grasps) if grasps else None,
        "peak_force_mean_n": statistics.fmean(r["peak_force"] for r in rows),
        "peak_force_max_n": max(r["peak_force"] for r in rows),
        "simulated_s": sim_s,
        "wall_s": sum(r["wall_s"] for r in rows),
        "control_ticks_per_s": sum(r["ticks"] for r in rows) / sum(r["wall_s"] for r in rows),
    }


def behaviour_metrics(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """
    :func:`handover_metrics` plus what an operator behaviour is judged by: any hand contact, the pull-back's
    opening delay and who holds the cup at the end.

    :param rows: At least one row of :func:`episode_row`
    :return: :func:`handover_metrics`' keys, ``hand_contact_any`` (share of episodes), ``pulls`` and
        ``opened_after_pull`` (counts), ``open_delay_max_s`` (None without an opening after a pull) and
        ``holder_at_end`` (count per :func:`holder`)
    """
    delays = [r["open_delay"] for r in rows if r["open_delay"] is not None]
    holders: dict[str, int] = {}
    for r in rows:
        holders[r["holder"]] = holders.get(r["holder"], 0) + 1
    return {
        **handover_metrics(rows),
        "hand_contact_any": sum(bool(r["hand_contact"]) for r in rows) / len(rows),
        "pulls": sum(r["pull_t"] is not None for r in rows),
        "opened_after_pull": len(delays),
        "open_delay_max_s": max(delays) if delays else None,
        "holder_at_end": holders,
    }


def target_met(behaviour: str, m: dict[str, Any]) -> bool:
    """
    Whether a behaviour's metrics meet its target of :data:`TARGETS` (and a peak force <= :data:`PEAK_LIMIT_N`).

    :param behaviour: The operator behaviour (a key of :data:`TARGETS`)
    :param m: Its :func:`behaviour_metrics`
    :raise ValueError: A behaviour without a target
    """
    force_ok = m["peak_force_max_n"] <= PEAK_LIMIT_N
    if behaviour in ("on_cue", "hold_5s", "hold_15s"):
        return force_ok and m["success_rate"] >= 0.98
    if behaviour == "move_again":
        return force_ok and m["success_rate"] >= 0.95
    if behaviour == "never":
        held = m["holder_at_end"].get("both", 0) + m["holder_at_end"].get("operator", 0)
        return (
            force_ok
            and m["failure_drop"] == 0
            and m["failure_safety_stop"] == 0
            and m["failure_timeout"] == 1.0
            and held == m["episodes"]
        )
    if behaviour == "pull_back":
        delay = m["open_delay_max_s"]
        opened = m["opened_after_pull"] == m["pulls"] > 0
        return force_ok and opened and delay is not None and delay <= 1.0 and m["hand_contact_any"] == 0
    raise ValueError(f"no target for {behaviour!r}")
