"""Speed of the handover scene: control ticks of a handover, simulation steps without rendering, one perception pass.

The goals: a control tick of ``CupHandover-v1``'s episode (perception every 2 ticks) at >= 100 ticks/s; a
simulation step without rendering at >= 100 steps/s; one perception pass (render, detect, back-project) <= 50 ms
at 640x480. Control ticks are timed on the scripted controller's handovers (seeds 0, 1, 2: the tracking, the
approach with the gripper in view, the grip), in interleaved rounds, for a ladder that adds one speed-up per rung
from robosuite's defaults to the scene's, with the physics alone (MuJoCo's 25 substeps per tick, no controller,
no rendering) as the ceiling. A perception pass is measured three ways: on the full frame with
robosuite's and MuJoCo's default visual quality (shadows, reflections, skybox, 4x multisampling), with
robosuite's own render call timed alone for reference; on the full frame with those switched off (the scene's
default); and while tracking, where the renderer draws only a window around the last detection.

    python -m benchmarks.robot_speed [--rounds 2] [--episodes 3]

Writes benchmarks/results/robot_speed.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from benchmarks.core import results_dir
from benchmarks.core.markdown import how_it_was_run
from robot_envs import CupHandoverScene, SceneConfig
from robot_envs.episode import EpisodeConfig, HandoverEpisode
from robot_envs.gym_env import CupHandoverVelocityEnvConfig
from robot_envs.perception import CupPose, RenderQuality, perceive
from sb3_noisy_a3c.common.provenance import provenance

RESULTS_DIR = results_dir()
STEP_GOAL = 100.0  # steps/s
TICK_GOAL = 100.0  # control ticks/s of a handover, perception every 2 ticks
PERCEPTION_GOAL_MS = 50.0


def busy_processes() -> list[str]:
    """Other processes using the CPU while the benchmark runs (they slow it down), with their nice level."""
    try:
        out = subprocess.run(
            ["ps", "-eo", "pid,stat,pcpu,ni,args", "--sort=-pcpu"], capture_output=True, text=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return []
    busy = []
    for line in out.strip().splitlines()[1:]:
        pid, stat, pcpu, nice, args = line.split(None, 4)
        # ps's %CPU is over the process's life: a stopped process (state T, paused for the run) takes none now
        if int(pid) != os.getpid() and float(pcpu) >= 5.0 and not stat.startswith("T") and not args.startswith("ps "):
            busy.append(f"`{args[:90]}` ({pcpu}% CPU, nice {nice})")
    return busy[:5]


def stats_ms(values: list[float]) -> dict[str, float]:
    v = sorted(values)
    return {"median": statistics.median(v), "mean": statistics.fmean(v), "p90": v[int(0.9 * (len(v) - 1))], "n": len(v)}


def step_rate(env: CupHandoverScene, n: int, action: np.ndarray) -> float:
    env.reset(seed=0)
    for _ in range(20):  # warm-up: robosuite compiles its controller math on the first steps
        env.step(action)
    start = time.perf_counter()
    for _ in range(n):
        env.step(action)
    return n / (time.perf_counter() - start)


class TimedEpisode(HandoverEpisode):
    """A handover episode that adds up the time of its two costly parts: driving the arm and perceiving."""

    def __init__(self, config: EpisodeConfig) -> None:
        super().__init__(config)
        self.drive_s = 0.0
        self.perceive_s = 0.0

    def _drive(self, setpoint: np.ndarray, finger: float) -> None:
        start = time.perf_counter()
        super()._drive(setpoint, finger)
        self.drive_s += time.perf_counter() - start

    def _perceive(self) -> None:
        start = time.perf_counter()
        super()._perceive()
        self.perceive_s += time.perf_counter() - start


def tick_ladder() -> list[tuple[str, EpisodeConfig]]:
    """The rungs, one change each: robosuite's defaults, then each speed-up of the scene's defaults in turn."""
    v1 = CupHandoverVelocityEnvConfig().episode
    scene = v1.scene
    plain = replace(
        v1,
        window_while_hidden=False,
        scene=replace(scene, control_every=1, render_quality=replace(scene.render_quality, cull=False)),
    )
    culled = replace(plain, scene=replace(plain.scene, render_quality=scene.render_quality))
    hidden = replace(culled, window_while_hidden=True)
    return [
        ("controllers on every substep, no culling, the full frame after a miss", plain),
        ("+ frustum culling of the window's render", culled),
        ("+ the window while the gripper hides the cup", hidden),
        ("+ controllers on every 5th substep (v1's default)", replace(hidden, scene=scene)),
    ]


def handover_ticks(config: EpisodeConfig, seeds: list[int]) -> dict[str, Any]:
    """Scripted handovers of ``config`` on ``seeds``: ticks/s, where the time went, and what happened."""
    episode = TimedEpisode(config)
    ticks = 0
    outcomes = []
    try:
        episode.reset(seed=seeds[0])  # warm-up: the first render, robosuite's first controller steps
        for _ in range(10):
            episode.tick()
        wall = 0.0
        drive = perceive_s = 0.0
        for seed in seeds:
            episode.reset(seed=seed)
            episode.drive_s = episode.perceive_s = 0.0
            start = time.perf_counter()
            while not episode.done:
                episode.tick()
            wall += time.perf_counter() - start
            ticks += episode.n_ticks
            drive += episode.drive_s
            perceive_s += episode.perceive_s
            outcomes.append({"seed": seed, "outcome": episode.outcome.value, "time_to_grasp": episode.time_to_grasp})
    finally:
        episode.close()
    return {
        "ticks": ticks,
        "ticks_per_s": ticks / wall,
        "drive_ms_per_tick": 1e3 * drive / ticks,
        "perceive_ms_per_tick": 1e3 * perceive_s / ticks,
        "other_ms_per_tick": 1e3 * (wall - drive - perceive_s) / ticks,
        "outcomes": outcomes,
    }


def physics_ceiling(ticks: int) -> float:
    """Ticks/s of MuJoCo's physics alone: 25 substeps of 2 ms per tick, no controller, no rendering."""
    scene = CupHandoverScene(SceneConfig())
    try:
        scene.reset(seed=0)
        m, d = scene.sim.model._model, scene.sim.data._data
        substeps = round(scene.control_timestep / scene.model_timestep)
        for _ in range(20 * substeps):
            mujoco.mj_step(m, d)
        start = time.perf_counter()
        for _ in range(ticks * substeps):
            mujoco.mj_step(m, d)
        return ticks / (time.perf_counter() - start)
    finally:
        scene.close()


def tick_rates(rounds: int, seeds: list[int]) -> dict[str, Any]:
    """The ladder in ``rounds`` interleaved rounds (the machine's speed drifts from one minute to the next)."""
    ladder = tick_ladder()
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name, _ in ladder}
    ceiling = []
    for _ in range(rounds):
        for name, config in ladder:
            runs[name].append(handover_ticks(config, seeds))
        ceiling.append(physics_ceiling(500))
    rungs = []
    for name, _ in ladder:
        rs = runs[name]
        rates = [r["ticks_per_s"] for r in rs]
        rungs.append(
            {
                "rung": name,
                "ticks_per_s": {"median": statistics.median(rates), "min": min(rates), "max": max(rates)},
                **{
                    key: statistics.median(r[key] for r in rs)
                    for key in ("drive_ms_per_tick", "perceive_ms_per_tick", "other_ms_per_tick")
                },
                "ticks": rs[0]["ticks"],
                "outcomes": rs[0]["outcomes"],
            }
        )
    return {"rounds": rounds, "seeds": seeds, "rungs": rungs, "physics_only_ticks_per_s": statistics.median(ceiling)}


def perception_passes(env: CupHandoverScene, n: int, use_roi: bool) -> dict[str, Any]:
    env.reset(seed=1)
    zero = np.zeros(env.action_dim)
    perceive(env, use_roi=use_roi)  # warm-up, and the first (full-frame) detection of a tracking run
    totals: list[float] = []
    stages: dict[str, list[float]] = {"render": [], "noise": [], "detect": [], "geometry": []}
    found = 0
    for _ in range(n):
        env.step(zero)  # the hand moves between passes
        start = time.perf_counter()
        pose = perceive(env, use_roi=use_roi)
        totals.append(1e3 * (time.perf_counter() - start))
        if isinstance(pose, CupPose):
            found += 1
            for key in stages:
                stages[key].append(pose.timings_ms.get(key, 0.0))
    return {
        "total_ms": stats_ms(totals),
        "stages_ms": {k: stats_ms(v) for k, v in stages.items() if v},
        "found": found,
        "passes": n,
    }


def robosuite_render(env: CupHandoverScene, n: int) -> dict[str, float]:
    env.reset(seed=1)
    cam = env.config.camera
    times = []
    env.sim.render(cam.width, cam.height, camera_name=cam.name, depth=True)
    for _ in range(n):
        start = time.perf_counter()
        env.sim.render(cam.width, cam.height, camera_name=cam.name, depth=True)
        times.append(1e3 * (time.perf_counter() - start))
    return stats_ms(times)


def run(steps: int, passes: int, out_dir: Path, rounds: int = 2, episodes: int = 3) -> dict[str, Any]:
    origin = provenance()  # of the code as it starts, whatever is edited while it runs
    busy = busy_processes()
    load_before = os.getloadavg()
    ticks = tick_rates(rounds, list(range(episodes)))
    env = CupHandoverScene(SceneConfig())
    zero = np.zeros(env.action_dim)
    moving = zero.copy()
    moving[:3] = [0.3, 0.0, 0.1]
    rates = {"zero action": step_rate(env, steps, zero), "moving the end effector": step_rate(env, steps, moving)}
    # robosuite's own render path with the scene's default visual flags (shadows, reflections, skybox on)
    full = perception_passes(env, passes, use_roi=False)
    tracking = perception_passes(env, passes, use_roi=True)
    env.close()
    # the same scene with robosuite's and MuJoCo's default visual quality: shadows, reflections, skybox, 4x MSAA
    rich = RenderQuality(shadows=True, reflections=True, skybox=True, msaa_samples=4)
    ref_env = CupHandoverScene(SceneConfig(render_quality=rich))
    reference = robosuite_render(ref_env, passes)
    reference_full = perception_passes(ref_env, passes, use_roi=False)
    ref_env.close()
    record: dict[str, Any] = {
        "provenance": origin,
        "other_processes": busy,
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "camera": {"width": env.config.camera.width, "height": env.config.camera.height},
        "control_freq": env.control_freq,
        "steps": steps,
        "control_ticks": ticks,
        "steps_per_s": rates,
        "robosuite_render_rgbd_ms": reference,
        "perception_full_frame_default_quality": reference_full,
        "perception_full_frame": full,
        "perception_tracking_roi": tracking,
        "goals": {"ticks_per_s": TICK_GOAL, "steps_per_s": STEP_GOAL, "perception_ms": PERCEPTION_GOAL_MS},
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "robot_speed.json").write_text(json.dumps(record, indent=1))
    text = markdown(record)
    (out_dir / "robot_speed.md").write_text(text)
    print(text)
    return record


def _ticks_section(r: dict[str, Any]) -> list[str]:
    """The control ticks of a handover, rung by rung, and the physics alone."""
    cam = r["camera"]
    t = r["control_ticks"]
    lines = [
        "## Control ticks of a handover",
        "",
        f"`CupHandover-v1`'s episode (perception every 2 ticks, {cam['width']}x{cam['height']} RGB-D), the scripted "
        f"controller, seeds {', '.join(map(str, t['seeds']))} ({t['rungs'][0]['ticks']} ticks), {t['rounds']} "
        "interleaved rounds; one change per rung. Goal: >= "
        f"{r['goals'].get('ticks_per_s', TICK_GOAL):.0f} ticks/s.",
        "",
        "| rung | ticks/s, median [range] | arm ms/tick | perception ms/tick | rest ms/tick | outcomes (time to grasp, s) |",
        "|---|---|---|---|---|---|",
    ]
    for g in t["rungs"]:
        rate = g["ticks_per_s"]
        outcomes = ", ".join(
            f"{o['outcome']} ({o['time_to_grasp']:.2f})" if o["time_to_grasp"] is not None else o["outcome"]
            for o in g["outcomes"]
        )
        lines.append(
            f"| {g['rung']} | {rate['median']:.1f} [{rate['min']:.1f}, {rate['max']:.1f}] | "
            f"{g['drive_ms_per_tick']:.1f} | {g['perceive_ms_per_tick']:.1f} | {g['other_ms_per_tick']:.1f} | {outcomes} |"
        )
    lines += [
        "",
        f"The physics alone (MuJoCo's 25 substeps per tick, no controller, no rendering): "
        f"{t['physics_only_ticks_per_s']:.0f} ticks/s.",
    ]
    return lines


def _steps_and_perception_section(r: dict[str, Any]) -> list[str]:
    """Simulation steps without rendering, and perception passes (the three ways, and their stages)."""
    cam = r["camera"]
    lines = [
        "## Simulation steps and perception passes",
        "",
        f"UR5e with OSC_POSE control at {r['control_freq']} Hz (25 physics substeps of 2 ms per step, the "
        "controllers on every 5th), no rendering; "
        f"perception at {cam['width']}x{cam['height']} RGB-D (Mesa EGL on the CPU).",
        "",
        "| what | figure | goal |",
        "|---|---|---|",
    ]
    for name, rate in r["steps_per_s"].items():
        lines.append(f"| simulation step, {name} | {rate:.0f} steps/s | >= {r['goals']['steps_per_s']:.0f} steps/s |")
    ref = r["robosuite_render_rgbd_ms"]
    lines.append(
        "| render alone, robosuite's `sim.render(..., depth=True)`, default visual quality | "
        f"{ref['median']:.1f} ms median | |"
    )
    for key, label in (
        ("perception_full_frame_default_quality", "full frame, default visual quality"),
        ("perception_full_frame", "full frame, shadows, reflections, skybox and MSAA off"),
        ("perception_tracking_roi", "tracking: a window around the last detection, same options"),
    ):
        p = r[key]
        lines.append(
            f"| perception pass, {label} | {p['total_ms']['median']:.1f} ms median, {p['total_ms']['p90']:.1f} ms p90 "
            f"(found {p['found']}/{p['passes']}) | <= {r['goals']['perception_ms']:.0f} ms |"
        )
    lines += [
        "",
        "Where a perception pass spends its time (median ms):",
        "",
        "| stage | full frame, default quality | full frame | tracking |",
        "|---|---|---|---|",
    ]
    cases = [
        r[k]["stages_ms"]
        for k in ("perception_full_frame_default_quality", "perception_full_frame", "perception_tracking_roi")
    ]
    for stage in cases[1]:
        lines.append(
            "| " + stage + " | " + " | ".join(f"{c.get(stage, {}).get('median', float('nan')):.2f}" for c in cases) + " |"
        )
    return lines


def markdown(r: dict[str, Any]) -> str:
    """The report of a run's record (as written to ``robot_speed.json``)."""
    machine = (
        f"Other processes on the CPU while it ran: {', '.join(r['other_processes']) or 'none above 5 %'}; "
        f"load average (1, 5, 15 min) {', '.join(f'{x:.2f}' for x in r['load_average_before'])} before, "
        f"{', '.join(f'{x:.2f}' for x in r['load_average_after'])} after. The machine has 2 cores."
    )
    sections = [["# Handover scene speed"], _ticks_section(r), _steps_and_perception_section(r), [machine]]
    sections.append([how_it_was_run(r["provenance"])])
    return "\n\n".join("\n".join(lines) for lines in sections)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=500, help="simulation steps timed per case")
    parser.add_argument("--passes", type=int, default=50, help="perception passes timed per case")
    parser.add_argument("--rounds", type=int, default=2, help="interleaved rounds of the control-tick ladder")
    parser.add_argument("--episodes", type=int, default=3, help="scripted handovers (seeds 0..N-1) per rung and round")
    parser.add_argument("--out", type=Path, default=RESULTS_DIR, help="results folder")
    args = parser.parse_args(argv)
    for name in ("steps", "passes", "rounds", "episodes"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be >= 1, got {getattr(args, name)}")
    run(args.steps, args.passes, args.out, args.rounds, args.episodes)


if __name__ == "__main__":
    main()
