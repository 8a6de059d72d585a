"""Table II: the pose pipeline's box centre and angle against the ground truth, on random handover scenes.

For each scene (``reset(seed=...)``: a random cup position, tilt and yaw in the operator's hand) the camera is
rendered and the pipeline run on the full frame; the "manual annotation" of the paper's Table II is the
simulator's ground truth projected into the image (the cup's centre and the image angle of its axis). The
same scenes are run twice: on the clean rendered frames, and with the Kinect-like sensor noise model on.

    python -m benchmarks.table2 --scenes 100                 # every condition, clean and noisy
    python -m benchmarks.table2 --scenes 100 --conditions right red-cup

Camera conditions: ``right`` is the default camera at the robot's right side, which sees the cup's front (Eq. 1's
P); ``left`` its mirror at the robot's left side, which sees the cup's back; ``oblique`` looks down on the operator
from above and in front, where Eq. (1)'s side-on view does not hold. The scenes are the same: the layout is the
world's, and a seed gives the same cup pose whichever camera looks at it. Cup conditions, with the default camera:
``red-cup`` and ``blue-cup`` (found by :class:`~robot_envs.perception.ColourCupDetector`), ``look-alikes`` (the
black cup with :func:`~robot_envs.scene.look_alikes` in view: a cup-sized black cylinder nearer the camera, a box
and a ball) and ``red-look-alikes`` (the red cup with red look-alikes).

Writes benchmarks/results/table2.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.core import results_dir
from benchmarks.core.markdown import how_it_was_run
from robot_envs import CupHandoverScene, SceneConfig
from robot_envs.perception import CupPose, SensorNoise
from robot_envs.settings import CAMERAS, CONDITIONS
from sb3_noisy_a3c.common.provenance import provenance

RESULTS_DIR = results_dir()
FIRST_SEED = 2000  # held out from the seeds the tests use
#: the issue's targets: (mean centre px, max centre px, mean angle deg, mean world position mm)
TARGETS = {"clean": (1.0, 3.0, 0.5, 5.0), "noisy": (2.0, 3.0, 1.0, 10.0)}
#: the paper's Table II (network output, manual annotation) for the black cup, full-HD Kinect V2 images
PAPER_TABLE2 = [
    (573.53, 246.22, -2.23, 573.44, 245.12, -2.24),
    (1087.75, 922.75, 34.13, 1087.69, 922.75, 33.96),
    (600.75, 243.25, 36.61, 601.14, 242.96, 37.10),
    (799.25, 714.53, 28.02, 799.51, 714.98, 28.07),
    (641.02, 760.25, -7.11, 640.86, 762.55, -7.11),
    (935.52, 659.25, 35.30, 934.22, 658.84, 36.01),
    (893.25, 722.25, -30.78, 892.79, 722.01, -30.09),
    (735.25, 444.25, 31.93, 734.82, 444.25, 32.10),
    (696.77, 494.25, -26.10, 696.93, 493.91, -26.60),
    (460.25, 856.23, -28.73, 461.75, 855.89, -28.16),
]


def angle_difference(a_deg: float, b_deg: float) -> float:
    """|a - b| for line angles (modulo 180 degrees), degrees."""
    d = (a_deg - b_deg + 90.0) % 180.0 - 90.0
    return abs(d)


def rotation_angle_deg(r_a: np.ndarray, r_b: np.ndarray) -> float:
    """The angle of the rotation between two orientations, degrees."""
    c = (np.trace(r_a.T @ r_b) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def measure_scene(env: CupHandoverScene, seed: int, noise: SensorNoise) -> dict[str, Any]:
    """One scene: reset with ``seed``, perceive on the full frame, compare with the ground truth."""
    env.reset(seed=seed)
    gx, gy, gtheta = env.ground_truth_box()
    row: dict[str, Any] = {"seed": seed, "gt_cx": gx, "gt_cy": gy, "gt_theta": gtheta}
    pose = env.perceive(noise=noise, rng=np.random.default_rng(seed), use_roi=False)  # the cup's detector
    if not isinstance(pose, CupPose):
        row.update(found=False, reason=pose.reason)
        return row
    cx, cy = pose.center
    true_rot = env.cup_rotation
    row.update(
        found=True,
        cx=cx,
        cy=cy,
        theta=pose.angle_deg,
        center_err_px=math.hypot(cx - gx, cy - gy),
        angle_err_deg=angle_difference(pose.angle_deg, gtheta),
        position_err_mm=1e3 * float(np.linalg.norm(pose.position - env.cup_position)),
        depth_err_mm=1e3 * float(np.linalg.norm(pose.surface_point - env.cup_position)) - 1e3 * env.config.cup.radius,
        # the camera cannot see the turn about the cup's own axis: compare the axis, and the whole rotation
        axis_err_deg=math.degrees(math.acos(min(1.0, float(pose.rotation[:, 1] @ true_rot[:, 1])))),
        rotation_err_deg=rotation_angle_deg(pose.rotation, true_rot),
        yaw_deg=env.cup_yaw_deg,
        depth_m=pose.depth,
    )
    return row


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    found = [r for r in rows if r["found"]]
    out: dict[str, Any] = {"scenes": len(rows), "found": len(found)}
    for key in ("center_err_px", "angle_err_deg", "position_err_mm", "axis_err_deg", "rotation_err_deg"):
        values = [r[key] for r in found]
        # nothing found: NaN, which prints as such and fails every target
        out[key] = {"mean": statistics.fmean(values), "max": max(values)} if values else {"mean": math.nan, "max": math.nan}
    return out


#: The conditions of the pose accuracy: every condition of a scene (the person's offer of v2 moves no camera)
POSE_CONDITIONS: tuple[str, ...] = tuple(c for c, scene in CONDITIONS.items() if scene.hand.motion is None)


def run(n_scenes: int, out_dir: Path, cameras: tuple[str, ...] = POSE_CONDITIONS) -> dict[str, Any]:
    """Each condition of ``cameras`` on the same ``n_scenes`` scenes, clean and with sensor noise."""
    origin = provenance()  # of the code as it starts, whatever is edited while it runs
    seeds = list(range(FIRST_SEED, FIRST_SEED + n_scenes))
    noises = {"clean": SensorNoise(enabled=False), "noisy": SensorNoise(enabled=True)}
    results: dict[str, Any] = {}
    for camera in cameras:
        env = CupHandoverScene(CONDITIONS[camera])
        try:
            for noise_name, noise in noises.items():
                # the default camera keeps the names of the earlier records
                name = noise_name if camera == "right" else f"{camera}-{noise_name}"
                results[name] = _condition(env, seeds, noise_name, noise)
                results[name]["camera"] = camera
                results[name]["cup_rgba"] = env.config.cup.rgba
        finally:
            env.close()
    cfg = SceneConfig()
    record: dict[str, Any] = {
        "provenance": origin,
        "scenes": n_scenes,
        "seeds": [seeds[0], seeds[-1]],
        "camera": {"width": cfg.camera.width, "height": cfg.camera.height, "fovy_deg": cfg.camera.fovy_deg},
        "cameras": {
            c: {"position": CONDITIONS[c].camera.position, "look_at": CONDITIONS[c].camera.look_at}
            for c in cameras
            if c in CAMERAS
        },
        "conditions": {c: _describe(CONDITIONS[c]) for c in cameras},
        "results": results,
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "table2.json").write_text(json.dumps(record, indent=1))
    (out_dir / "table2.md").write_text(markdown(record))
    print(markdown(record))
    return record


def _describe(cfg: SceneConfig) -> str:
    """A condition in words: camera position, cup colour, objects in view."""
    return (
        f"camera at {cfg.camera.position}, cup rgba {cfg.cup.rgba}, "
        + (f"{len(cfg.distractors)} other objects in view" if cfg.distractors else "no other object in view")
        + (", the cup's axis from the depth image" if cfg.orientation == "depth" else "")
        + (f", regions split at {cfg.depth_edge * 100:g} cm depth edges" if cfg.depth_edge is not None else "")
        + (", the robot's self-filter" if cfg.self_filter else "")
        + (", found by its shape and depth" if cfg.detector == "shape" else "")
    )


def _condition(env: CupHandoverScene, seeds: list[int], name: str, noise: SensorNoise) -> dict[str, Any]:
    """The scenes of ``seeds`` with one camera and one noise model: rows, summary and targets."""
    rows = [measure_scene(env, s, noise) for s in seeds]
    summary = summarise(rows)
    t = TARGETS[name]
    summary["targets"] = {"mean_center_px": t[0], "max_center_px": t[1], "mean_angle_deg": t[2], "mean_position_mm": t[3]}
    summary["targets_met"] = bool(
        summary["found"] == summary["scenes"]
        and summary["center_err_px"]["mean"] <= t[0]
        and summary["center_err_px"]["max"] <= t[1]
        and summary["angle_err_deg"]["mean"] <= t[2]
        and summary["position_err_mm"]["mean"] <= t[3]
    )
    s = summary
    print(
        f"{env.config.camera.position} {name}: found {s['found']}/{s['scenes']}, "
        f"centre {s['center_err_px']['mean']:.2f}/{s['center_err_px']['max']:.2f} px, "
        f"angle {s['angle_err_deg']['mean']:.2f}/{s['angle_err_deg']['max']:.2f} deg, "
        f"position {s['position_err_mm']['mean']:.2f}/{s['position_err_mm']['max']:.2f} mm",
        flush=True,
    )
    return {"noise": noise.__dict__, "summary": summary, "rows": rows}


def paper_errors() -> dict[str, float]:
    """Mean and max centre and angle errors of the paper's Table II."""
    centre = [math.hypot(a - d, b - e) for a, b, _, d, e, _ in PAPER_TABLE2]
    angle = [angle_difference(t, u) for _, _, t, _, _, u in PAPER_TABLE2]
    return {
        "center_mean": statistics.fmean(centre),
        "center_max": max(centre),
        "angle_mean": statistics.fmean(angle),
        "angle_max": max(angle),
    }


def _condition_section(res: dict[str, Any]) -> list[str]:
    """A condition's section: its first ten scenes against the ground truth, and its errors against the targets."""
    lines: list[str] = []
    noise = res["noise"]
    clean = not noise["enabled"]
    title = (
        "clean rendered frames"
        if clean
        else (
            f"with sensor noise (depth sigma {1e3 * noise['depth_sigma_1m']:g} mm at 1 m growing with z^2, "
            f"{1e3 * noise['depth_step']:g} mm steps, colour sigma {noise['rgb_sigma']:g})"
        )
    )
    lines += [
        f"## {res.get('camera', 'right').capitalize()}, {'clean' if clean else 'noisy'}: {title}",
        "",
        "| scene | C_x (px) | C_y (px) | theta (deg) | C'_x (px) | C'_y (px) | theta' (deg) |",
    ]
    lines.append("|---|---|---|---|---|---|---|")
    for r in res["rows"][:10]:
        if r["found"]:
            lines.append(
                f"| {r['seed']} | {r['cx']:.2f} | {r['cy']:.2f} | {r['theta']:.2f} | "
                f"{r['gt_cx']:.2f} | {r['gt_cy']:.2f} | {r['gt_theta']:.2f} |"
            )
        else:
            lines.append(
                f"| {r['seed']} | not found: {r['reason']} | | | {r['gt_cx']:.2f} | {r['gt_cy']:.2f} | {r['gt_theta']:.2f} |"
            )
    s = res["summary"]
    t = s["targets"]
    lines += [
        "",
        f"Over all {s['scenes']} scenes (found in {s['found']}):",
        "",
        "| error | mean | max | target |",
        "|---|---|---|---|",
        f"| centre (px) | {s['center_err_px']['mean']:.3f} | {s['center_err_px']['max']:.3f} | "
        f"mean <= {t['mean_center_px']:g}" + (f", max <= {t['max_center_px']:g}" if clean else "") + " |",
        f"| angle theta (deg) | {s['angle_err_deg']['mean']:.3f} | {s['angle_err_deg']['max']:.3f} | "
        f"mean <= {t['mean_angle_deg']:g} |",
        f"| world position of the centre (mm) | {s['position_err_mm']['mean']:.2f} | {s['position_err_mm']['max']:.2f} | "
        f"mean <= {t['mean_position_mm']:g} |",
        f"| cup axis direction, Eq. (1), (3) (deg) | {s['axis_err_deg']['mean']:.2f} | {s['axis_err_deg']['max']:.2f} | |",
        f"| full orientation, incl. the unseen turn about the axis (deg) | {s['rotation_err_deg']['mean']:.2f} | "
        f"{s['rotation_err_deg']['max']:.2f} | |",
        "",
        f"Targets met: **{'yes' if s['targets_met'] else 'no'}**.",
        "",
    ]
    if not clean and max(res.get("cup_rgba", (0.0, 0.0, 0.0))[:3]) < 0.2:
        lines += [
            "The colour noise leaves the black cup's box where it was: the cup renders at about 8/255 and its "
            "background at 100/255 or more, so noise of this size flips no pixel across the detector's threshold (60); "
            "the depth noise is what moves the world position.",
            "",
        ]
    return lines


def markdown(record: dict[str, Any]) -> str:
    cam = record["camera"]
    paper = paper_errors()
    lines = [
        "# Table II: cup centre and angle, pipeline against ground truth",
        "",
        f"{record['scenes']} random handover scenes (seeds {record['seeds'][0]} to {record['seeds'][1]}), "
        f"{cam['width']}x{cam['height']} RGB-D camera, vertical field of view {cam['fovy_deg']:g} degrees. "
        "Ground truth (the paper's \"manual annotation\", primed columns): the cup's centre projected into the image "
        "and the image angle of its projected axis, from the simulator. Pixel coordinates are continuous "
        "(pixel i spans [i, i + 1)), theta in degrees, positive counter-clockwise on screen.",
        "",
    ]
    conditions = record.get("conditions", {"right": _describe(SceneConfig())})
    lines += [
        "Per condition (the same scenes for each):",
        "",
        *(f"- `{name}`: {text}" for name, text in conditions.items()),
        "",
        "| condition | frames | found | centre px (mean / max) | angle deg (mean) | position mm (mean / max) | "
        "axis deg (mean) | full orientation deg (mean) | targets met |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for res in record["results"].values():
        s = res["summary"]
        lines.append(
            f"| {res.get('camera', 'right')} | {'noisy' if res['noise']['enabled'] else 'clean'} | "
            f"{s['found']}/{s['scenes']} | {s['center_err_px']['mean']:.3f} / {s['center_err_px']['max']:.3f} | "
            f"{s['angle_err_deg']['mean']:.3f} | {s['position_err_mm']['mean']:.2f} / {s['position_err_mm']['max']:.2f} | "
            f"{s['axis_err_deg']['mean']:.2f} | {s['rotation_err_deg']['mean']:.2f} | "
            f"{'yes' if s['targets_met'] else 'no'} |"
        )
    lines.append("")
    for res in record["results"].values():
        lines += _condition_section(res)
    lines += [
        "## The paper's Table II (black cup, full-HD Kinect V2, network output against manual annotation)",
        "",
        f"Centre error mean {paper['center_mean']:.2f} px, max {paper['center_max']:.2f} px; "
        f"angle error mean {paper['angle_mean']:.2f} deg, max {paper['angle_max']:.2f} deg.",
        "",
        "| C_x | C_y | theta | C'_x | C'_y | theta' |",
        "|---|---|---|---|---|---|",
        *(f"| {a:.2f} | {b:.2f} | {c:.2f} | {d:.2f} | {e:.2f} | {f:.2f} |" for a, b, c, d, e, f in PAPER_TABLE2),
        "",
        how_it_was_run(record["provenance"]),
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", type=int, default=100, help="number of random scenes")
    parser.add_argument("--out", type=Path, default=RESULTS_DIR, help="results folder")
    parser.add_argument(
        "--conditions", nargs="+", default=list(POSE_CONDITIONS), help=f"conditions (accepted: {', '.join(POSE_CONDITIONS)})"
    )
    args = parser.parse_args(argv)
    if args.scenes < 1:
        parser.error("--scenes must be >= 1")
    for name in args.conditions:
        if name not in POSE_CONDITIONS:
            parser.error(f"unknown condition {name!r}; accepted: {', '.join(POSE_CONDITIONS)}")
    run(args.scenes, args.out, tuple(args.conditions))


if __name__ == "__main__":
    main()
