"""A handover as the camera sees it: one seeded episode of a controller, written as a GIF for the docs.

    python -m benchmarks.handover_video --env v2 --controller feed-forward --seed 1000
    python -m benchmarks.handover_video --env v2 --controller benchmarks/results/handover_rl/v2_noisy_ppo_s0

Any controller of ``benchmarks.handover_eval`` (``scripted``, ``proportional``, ``feed-forward``, a training run's
folder, ``+sampled`` appended or not) on any of its conditions and operator behaviours. The frames are the scene
camera's colour image every ``--every`` control ticks, at half size, with the time, the controller's phase and the
wrist force written in; the GIF plays them at ``--speed`` times the episode's pace. Writes ``--out`` (default
docs/img/handover_<env>.gif) and, beside it, a JSON of the episode's outcome and how it was made.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from benchmarks.handover_eval import check_controller, controller_model, controller_name, make_env, run_episode
from robot_envs.episode import OPERATOR_BEHAVIOURS, HandoverEpisode
from robot_envs.settings import CONDITIONS
from sb3_noisy_a3c.common.provenance import provenance

DOCS_IMG = Path(__file__).resolve().parent.parent / "docs" / "img"


class FrameGrabber:
    """
    Keeps the scene camera's image every ``every`` ticks of an episode, half size, annotated.

    :param every: Ticks between two frames
    """

    def __init__(self, every: int) -> None:
        self.every = every
        self.frames: list[np.ndarray] = []
        self._ticks = 0

    def __call__(self, episode: HandoverEpisode) -> None:
        self._ticks += 1
        if self._ticks % self.every and not episode.done:
            return
        rgb = np.ascontiguousarray(episode.scene.rgbd_renderer.render(None).rgb[::2, ::2])
        force = episode.ticks[-1].force if episode.ticks else np.full(3, np.nan)
        magnitude = float(np.linalg.norm(force)) if np.all(np.isfinite(force)) else 0.0
        text = f"t {episode.t:5.2f} s  {episode.phase.value}  {magnitude:4.1f} N"
        cv2.putText(rgb, text, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 3, cv2.LINE_AA)
        cv2.putText(rgb, text, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1, cv2.LINE_AA)
        self.frames.append(rgb)


def write_gif(frames: list[np.ndarray], path: Path, fps: float, colours: int = 128) -> None:
    """
    The frames as a looping GIF, each shown ``1 / fps`` seconds, in one palette of ``colours`` colours taken from
    the first frame (the scene changes little: a shared palette keeps the file small and the colours steady).
    """
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    first = Image.fromarray(frames[0]).quantize(colors=colours, method=Image.Quantize.MEDIANCUT)
    rest = [Image.fromarray(f).quantize(palette=first, dither=Image.Dither.NONE) for f in frames[1:]]
    first.save(path, save_all=True, append_images=rest, duration=round(1000.0 / fps), loop=0, optimize=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", choices=("v0", "v1", "v2"), default="v2")
    parser.add_argument("--controller", default="feed-forward", help="a controller of benchmarks.handover_eval")
    parser.add_argument("--seed", type=int, default=1000, help="the episode's seed (held-out: 1000..)")
    parser.add_argument("--condition", default="right", help=f"accepted: {', '.join(CONDITIONS)}")
    parser.add_argument("--behaviour", default="on_cue", help=f"accepted: {', '.join(OPERATOR_BEHAVIOURS)}")
    parser.add_argument("--every", type=int, default=4, help="control ticks between two frames")
    parser.add_argument("--speed", type=float, default=2.0, help="playback speed against the episode's time")
    parser.add_argument("--out", type=Path, default=None, help="the GIF (default docs/img/handover_<env>.gif)")
    args = parser.parse_args(argv)
    if args.condition not in CONDITIONS:
        parser.error(f"unknown condition {args.condition!r}; accepted: {', '.join(CONDITIONS)}")
    if args.behaviour not in OPERATOR_BEHAVIOURS:
        parser.error(f"unknown behaviour {args.behaviour!r}; accepted: {', '.join(OPERATOR_BEHAVIOURS)}")
    if args.every < 1 or not args.speed > 0:
        parser.error(f"--every must be >= 1 and --speed > 0, got {args.every} and {args.speed}")
    try:
        check_controller(args.controller, args.env)
    except ValueError as exc:
        parser.error(str(exc))
    out: Path = args.out or DOCS_IMG / f"handover_{args.env}.gif"
    info = provenance()  # before the run: the code that ran
    env = make_env(args.env, args.condition)
    try:
        model, sampled = controller_model(args.controller, env)
        grab = FrameGrabber(args.every)
        row = run_episode(env, model, args.seed, args.behaviour, sampled, on_tick=grab)
        dt = env.episode.config.servo.dt if env.episode is not None else 0.05
    finally:
        env.close()
    write_gif(grab.frames, out, fps=args.speed / (args.every * dt))
    record: dict[str, Any] = {
        "env": args.env,
        "controller": controller_name(args.controller),
        "condition": args.condition,
        "behaviour": args.behaviour,
        "seed": args.seed,
        "frames": len(grab.frames),
        "episode": {k: row[k] for k in ("outcome", "reason", "t", "time_to_grasp", "peak_force", "hand_contact")},
        "command": "python -m benchmarks.handover_video " + " ".join(sys.argv[1:] if argv is None else argv),
        "provenance": info,
    }
    out.with_suffix(".json").write_text(json.dumps(record, indent=1))
    print(f"{out}: {len(grab.frames)} frames, {row['outcome']} at {row['t']:.2f} s ({record['controller']})")


if __name__ == "__main__":
    main()
