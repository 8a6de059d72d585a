"""Fig. 9 and Fig. 10 of the paper from one scripted handover in the scene, and a video of it.

Paper: Sec. IV, Fig. 9 (the stepped servo: e_x and x_G, e_y and y_G over time) and Fig. 10 (Fz and the gripper
over time: first contact, the 3 N grip, Fz-zeroing impedance control, 2 s of zero force, transfer at 2 cm/s).

The episode is :class:`robot_envs.episode.HandoverEpisode` with its defaults (the hand's path of three moves
with pauses, the whole handover through to placing the cup), driven by the stepped servo's automatic mode. The
paper's axes are the servo's: Y is the approach, world x in the scene (the side grasp points along +x); the
paper's X is world y, its Z world z. Errors are ``e = estimate - gripper`` (Eq. 6) with the perception estimate,
as the controller sees them.

    python -m benchmarks.servo_curves [--seed 7] [--no-video]

Writes benchmarks/results/servo_curves/{fig9.png,fig10.png,episode.csv,transitions.csv,episode.mp4,summary.md} and
copies the figures to docs/img/.
"""

from __future__ import annotations

import argparse
import csv
import shutil
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from benchmarks.core import results_dir
from benchmarks.core.figures import save_figure
from robot_envs.control import Phase, TransitionLog
from robot_envs.episode import EpisodeConfig, HandoverEpisode, Tick
from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown

RESULTS = results_dir("servo_curves")
DOCS_IMG = Path(__file__).resolve().parent.parent / "docs" / "img"
#: paper axis name -> world axis index (the servo's approach axis, world x, is the paper's Y)
PAPER_AXES = {"x": 1, "y": 0, "z": 2}


def run_episode(seed: int, video: Path | None, video_every: int = 4) -> tuple[HandoverEpisode, list[np.ndarray]]:
    """Run the scripted episode; frames of the scene camera every ``video_every`` ticks (with ``video``)."""
    episode = HandoverEpisode(EpisodeConfig())
    frames: list[np.ndarray] = []
    episode.reset(seed=seed)
    while not episode.done:
        episode.tick()
        if video is not None and episode.n_ticks % video_every == 0:
            frames.append(np.asarray(episode.scene.rgbd_renderer.render().rgb))
    return episode, frames


def write_csv(ticks: list[Tick], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "t_s",
                "phase",
                *(f"gripper_{a}_m" for a in "xyz"),
                *(f"setpoint_{a}_m" for a in "xyz"),
                *(f"estimate_{a}_m" for a in "xyz"),
                "found",
                *(f"cup_{a}_m" for a in "xyz"),
                *(f"force_{a}_n" for a in "xyz"),
                "fz_n",
                "finger_cmd",
                "hand_holds_cup",
            ]
        )
        for k in ticks:
            w.writerow(
                [
                    f"{k.t:.3f}",
                    k.phase.value,
                    *(f"{v:.5f}" for v in k.gripper_pos),
                    *(f"{v:.5f}" for v in k.setpoint),
                    *(f"{v:.5f}" for v in k.estimate),
                    int(k.found),
                    *(f"{v:.5f}" for v in k.cup_pos),
                    *(f"{v:.3f}" for v in k.force),
                    f"{k.fz:.3f}",
                    f"{k.finger:.0f}",
                    int(k.hand_holds_cup),
                ]
            )


def _mark_transitions(ax: plt.Axes, log: TransitionLog, names: tuple[str, ...]) -> None:
    for t, dst in zip(log.t, log.dst, strict=True):
        if dst in names:
            ax.axvline(t, color="0.6", lw=0.8, ls=":")
            ax.text(t, 1.0, f" {dst}", transform=ax.get_xaxis_transform(), rotation=90, va="top", fontsize=7, color="0.4")


def fig9(ticks: list[Tick], log: TransitionLog, path: Path) -> None:
    # the servo's part of the episode, as in the paper: up to a few seconds after the grip (afterwards the estimate
    # is no longer updated: the cup is in the gripper)
    grip_t = next((t for t, dst in zip(log.t, log.dst, strict=True) if dst == Phase.GRIP.value), ticks[-1].t)
    ticks = [k for k in ticks if k.t <= grip_t + 3.0]
    t = np.array([k.t for k in ticks])
    grip = np.stack([k.gripper_pos for k in ticks])
    est = np.stack([k.estimate for k in ticks])
    est[t > grip_t] = np.nan
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for ax, name in zip(axes, ("x", "y"), strict=True):
        i = PAPER_AXES[name]
        err = (est[:, i] - grip[:, i]) * 1000
        ax.plot(t, err, color="tab:blue", label=f"$e_{name}$ (estimate - gripper)")
        ax.set_ylabel(f"$e_{name}$ (mm)", color="tab:blue")
        ax.axhspan(-30, 30, color="tab:green", alpha=0.08, label="Area1 (|e| < 30 mm)")
        twin = ax.twinx()
        twin.plot(t, grip[:, i] * 1000, color="tab:orange", label=f"${name}_G$ (gripper)")
        twin.set_ylabel(f"${name}_G$ (mm, world {'xyz'[i]})", color="tab:orange")
        ax.set_xlabel("t (s)")
        ax.set_title(f"({'ab'[name == 'y']}) paper {name.upper()} = world {'xyz'[i]}" + (" (approach)" if name == "y" else ""))
        _mark_transitions(ax, log, ("approach", "seek_contact", "grip", "track"))
        lines = ax.get_legend_handles_labels()
        tl = twin.get_legend_handles_labels()
        ax.legend(lines[0] + tl[0], lines[1] + tl[1], loc="lower right", fontsize=8)
    fig.suptitle("Fig. 9: stepped servo (Table I areas, Eq. 6-8) in the scripted handover")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def fig10(ticks: list[Tick], log: TransitionLog, path: Path) -> None:
    t = np.array([k.t for k in ticks])
    fz = np.array([k.fz for k in ticks])
    fmag = np.array([np.linalg.norm(k.force) for k in ticks])
    grip = np.stack([k.gripper_pos for k in ticks])
    finger = np.array([k.finger for k in ticks])
    fig, ax = plt.subplots(figsize=(11, 4.5))
    ax.plot(t, fz, color="tab:orange", label="$F_z$ (approach axis, over the baseline)")
    ax.plot(t, fmag, color="tab:red", lw=0.8, alpha=0.6, label="|F| (over the baseline)")
    ax.axhline(3.0, color="tab:red", ls="--", lw=0.8, label="3 N grip threshold")
    ax.set_ylabel("force (N)")
    ax.set_xlabel("t (s)")
    twin = ax.twinx()
    twin.plot(t, grip[:, 0] * 1000, color="tab:blue", label="$y_G$: gripper along the approach (world x)")
    twin.plot(t, grip[:, 2] * 1000, color="tab:cyan", lw=0.8, label="gripper height (world z)")
    twin.set_ylabel("gripper position (mm)")
    lo, hi = twin.get_ylim()
    twin.fill_between(t, lo, hi, where=finger > 0, color="tab:blue", alpha=0.06, step="post", label="gripper closed")
    twin.set_ylim(lo, hi)
    _mark_transitions(ax, log, ("contact", "grip", "impedance", "carry", "place", "done"))
    lines, labels = ax.get_legend_handles_labels()
    tl, tlab = twin.get_legend_handles_labels()
    ax.legend(lines + tl, labels + tlab, loc="upper left", fontsize=8)
    ax.set_title("Fig. 10: first contact, 3 N grip, Fz-zeroing impedance, 2 s of zero force, carry at 2 cm/s")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def write_video(frames: list[np.ndarray], path: Path, fps: float) -> str:
    """An MP4 through imageio's ffmpeg; a GIF through imageio's pillow plugin when ffmpeg is missing."""
    import imageio.v2 as imageio

    small: list[Any] = [f[::2, ::2] for f in frames]  # 320x240
    try:
        imageio.mimwrite(path, small, fps=fps, codec="libx264", quality=6, macro_block_size=8)
        return path.name
    except (ImportError, RuntimeError, ValueError):
        gif = path.with_suffix(".gif")
        imageio.mimwrite(gif, small[::2], duration=2.0 / fps)
        return gif.name


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--no-video", action="store_true")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    record = provenance()  # before the run: the code that ran
    video_every = 4
    episode, frames = run_episode(args.seed, None if args.no_video else out / "episode.mp4", video_every)
    try:
        ticks = episode.ticks
        log = TransitionLog.from_transitions(episode.controller.log)
        write_csv(ticks, out / "episode.csv")
        with open(out / "transitions.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t_s", "from", "to", "reason"])
            w.writerows(zip(log.t, log.src, log.dst, log.reason, strict=True))
        fig9(ticks, log, out / "fig9.png")
        fig10(ticks, log, out / "fig10.png")
        DOCS_IMG.mkdir(parents=True, exist_ok=True)
        for name in ("fig9.png", "fig10.png"):
            shutil.copyfile(out / name, DOCS_IMG / f"handover_{name}")
        video = write_video(frames, out / "episode.mp4", fps=20 / video_every) if frames else None
        grip_t = next((tr.t for tr in episode.controller.log if tr.dst is Phase.GRIP), None)
        lines = [
            "# Scripted handover: Fig. 9 and Fig. 10",
            "",
            f"Seed {args.seed}: outcome **{episode.outcome.value}** ({episode.outcome_reason}) after {episode.t:.1f} s "
            f"simulated; grip at {grip_t} s; peak contact force {episode.peak_force:.1f} N; "
            f"{episode.n_perceived} perception passes.",
            "",
            "| t (s) | from | to | reason |",
            "|---|---|---|---|",
            *(
                f"| {t:.2f} | {s} | {d} | {r.replace('|', chr(92) + '|')} |"
                for t, s, d, r in zip(log.t, log.src, log.dst, log.reason, strict=True)
            ),
            "",
            "![Fig. 9](fig9.png)",
            "",
            "![Fig. 10](fig10.png)",
            "",
            f"Video of the scene camera (every {video_every}th tick, 320x240): `{video}`" if video else "",
            "",
            "## Provenance",
            "",
            provenance_markdown(record),
        ]
        (out / "summary.md").write_text("\n".join(lines))
        print("\n".join(lines[: 8 + len(log.t)]))
    finally:
        episode.close()


if __name__ == "__main__":
    main()
