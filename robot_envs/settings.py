"""The named episode settings: what a ``CupHandover-v0`` or ``-v1`` episode is, and the evaluation conditions.

One place for the settings that were layered over four (the controller's defaults, the episode's, the gym envs'
and the benchmarks'): the gym envs take their default episodes from here, and the benchmarks their conditions.

- :func:`v0_episode`: ``robot_envs/CupHandover-v0`` (the discrete servo flags), as it was published: one move of the
  hand, a 60 s limit, perception every 4 ticks, the fixed side grasp, tilts within +-20 degrees, robosuite's
  controllers on every physics substep and the full frame after every miss.
- :func:`v1_episode`: ``robot_envs/CupHandover-v1`` (the gripper's velocity): the episode's defaults (the gripper
  oriented to the perceived cup, tilts within +-35 degrees), one move of the hand, a 60 s limit, perception every
  2 ticks.
- :func:`v2_episode`: ``robot_envs/CupHandover-v2`` (the gripper's velocity, a person's hand): v1's episode with the
  operator of :class:`~robot_envs.hand.HumanMotion` (a minimum-jerk reach from a rest pose to a handover location
  in the region, sway and tremor; by default ``"simultaneous"``: moving until a finger touches the cup), cups
  offered at tilts within +-60 degrees and any yaw (the handle anywhere), and the pipeline's estimates 0.1 s late
  and lost on 5 % of its passes.
- All three end successfully once the operator has let go and the robot holds the cup (the carry after it has no
  decision in it). The scripted episode (:class:`~robot_envs.episode.EpisodeConfig`'s own defaults) carries the cup
  to the target and places it; its handover state machine is :func:`~robot_envs.episode.handover_defaults`.
- :data:`CONDITIONS`: the scenes of the evaluations (Table II's pose accuracy, the handover evaluation): the
  cameras ``right`` (the default), ``left`` and ``oblique`` (and ``oblique-depth``: the cup's axis read in 3-D from
  the depth image; ``oblique-self``: with the robot's self-filter besides), ``front`` and ``above`` (with the
  pipeline of ``oblique-self``), red, blue, grey, white and two-coloured cups, look-alike objects in view.
  :func:`episode_for` puts a task's episode in one of them; :func:`episode_with_moves` is the scripted
  episode with a given number of the hand's moves (the operator-behaviour benchmark).
"""

from __future__ import annotations

from dataclasses import replace

from robot_envs.episode import EpisodeConfig
from robot_envs.hand import HumanMotion, OfferMode
from robot_envs.scene import LEFT_CAMERA, CameraConfig, CupConfig, HandConfig, SceneConfig, look_alikes

#: The tasks by name: the gym envs' default episodes
TASKS = ("v0", "v1", "v2")
#: The cup colours of the conditions (0..1 per channel)
RED, BLUE = (0.75, 0.08, 0.06, 1.0), (0.10, 0.20, 0.80, 1.0)
GREY, WHITE = (0.55, 0.55, 0.55, 1.0), (0.92, 0.92, 0.90, 1.0)

#: The camera conditions, by name
CAMERAS: dict[str, CameraConfig] = {
    "right": CameraConfig(),
    "left": LEFT_CAMERA,
    # in front of the operator, above and to the right, looking down: Eq. (1)'s side-on view no longer holds
    "oblique": CameraConfig(position=(1.0, -0.7, 1.5), look_at=(0.05, 0.0, 1.16)),
    # facing the robot from the operator's side, above the operator's forearm: the robot behind the cup in the image
    "front": CameraConfig(position=(0.85, -0.40, 1.65), look_at=(0.05, 0.0, 1.16)),
    # high above the operator's space at the robot's right, looking down at 57 degrees
    "above": CameraConfig(position=(0.05, -0.55, 2.0), look_at=(0.05, 0.0, 1.16)),
}


def camera_anywhere(camera: CameraConfig) -> SceneConfig:
    """
    The scene of a camera that is not level, with the pipeline for it: the cup's axis in 3-D from the depth image
    instead of Eq. (1), the regions of the cup's colour split at 5 cm depth edges, the robot's own pixels left out
    (its self-filter).

    :param camera: The camera
    """
    return SceneConfig(camera=camera, orientation="depth", depth_edge=0.05, self_filter=True)


#: Every condition: its scene (camera, cup, objects in view, where the cup's orientation is read from)
CONDITIONS: dict[str, SceneConfig] = {
    **{name: SceneConfig(camera=CAMERAS[name]) for name in ("right", "left", "oblique")},
    # the oblique camera with the depth image's help: the cup's axis in 3-D instead of Eq. (1), and the regions of
    # the cup's colour split at depth edges (the black gripper, seen from above, meets the black cup in the image)
    "oblique-depth": SceneConfig(camera=CAMERAS["oblique"], orientation="depth", depth_edge=0.05),
    # and the robot's own gripper left out of the image (the self-filter)
    "oblique-self": camera_anywhere(CAMERAS["oblique"]),
    "front": camera_anywhere(CAMERAS["front"]),
    "above": camera_anywhere(CAMERAS["above"]),
    "red-cup": SceneConfig(cup=CupConfig(rgba=RED)),
    "blue-cup": SceneConfig(cup=CupConfig(rgba=BLUE)),
    "look-alikes": SceneConfig(distractors=look_alikes()),
    "red-look-alikes": SceneConfig(cup=CupConfig(rgba=RED), distractors=look_alikes(RED)),
    # cups no colour rule tells from the room, found by their shape and depth in the operator's space
    "grey-cup": SceneConfig(cup=CupConfig(rgba=GREY), detector="shape", depth_edge=0.05),
    "white-cup": SceneConfig(cup=CupConfig(rgba=WHITE), detector="shape", depth_edge=0.05),
    "two-colour-cup": SceneConfig(cup=CupConfig(rgba=WHITE, band_rgba=RED), detector="shape", depth_edge=0.05),
    "grey-look-alikes": SceneConfig(
        cup=CupConfig(rgba=GREY), distractors=look_alikes(GREY), detector="shape", depth_edge=0.05
    ),
    # v2 only: the person stops at the handover location (HandoverSim's "hold still"; v2's default is "simultaneous")
    "hold-still": SceneConfig(hand=HandConfig(motion=HumanMotion(mode="hold_still"))),
}
#: What a condition sets of a task's scene (:func:`episode_for`; the person's offer, ``hand.motion.mode``, besides)
CONDITION_FIELDS = ("camera", "cup", "distractors", "orientation", "depth_edge", "detector", "self_filter")
#: The grasps of :func:`episode_with_moves`
GRASPS = ("oriented", "fixed")


def v0_episode() -> EpisodeConfig:
    """``robot_envs/CupHandover-v0``'s episode (see the module's docstring)."""
    scene = SceneConfig(horizon=1200, control_every=1, hand=HandConfig(n_moves=1, tilt_range_deg=(-20.0, 20.0)))
    return EpisodeConfig(scene=scene, perceive_every=4, end_at="handover", orient_to_cup=False, window_while_hidden=False)


def v1_episode() -> EpisodeConfig:
    """``robot_envs/CupHandover-v1``'s episode (see the module's docstring)."""
    return EpisodeConfig(scene=SceneConfig(horizon=1200, hand=HandConfig(n_moves=1)), perceive_every=2, end_at="handover")


def v2_episode(mode: OfferMode = "simultaneous") -> EpisodeConfig:
    """
    ``robot_envs/CupHandover-v2``'s episode (see the module's docstring).

    :param mode: The person's offer, ``"simultaneous"`` (moving until a finger touches the cup) or ``"hold_still"``
    """
    v1 = v1_episode()
    hand = replace(v1.scene.hand, motion=HumanMotion(mode=mode), tilt_range_deg=(-60.0, 60.0), yaw_range_deg=(-180.0, 180.0))
    return replace(v1, scene=replace(v1.scene, hand=hand), perception_latency=0.1, perception_dropout=0.05)


def task_episode(task: str) -> EpisodeConfig:
    """
    A task's default episode.

    :param task: One of :data:`TASKS`
    """
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; accepted: {', '.join(TASKS)}")
    return {"v0": v0_episode, "v1": v1_episode, "v2": v2_episode}[task]()


def episode_for(task: str, condition: str) -> EpisodeConfig:
    """
    A task's default episode with a condition's camera, cup and objects in view.

    :param task: One of :data:`TASKS`
    :param condition: A name of :data:`CONDITIONS`
    """
    base = task_episode(task)
    if condition not in CONDITIONS:
        raise ValueError(f"unknown condition {condition!r}; accepted: {', '.join(CONDITIONS)}")
    cond = CONDITIONS[condition]
    hand = base.scene.hand
    if cond.hand.motion is not None:  # a condition of the person's offer: only for a task with a person (v2)
        if hand.motion is None:
            raise ValueError(f"condition {condition!r} sets the person's offer: it needs task v2, not {task!r}")
        hand = replace(hand, motion=replace(hand.motion, mode=cond.hand.motion.mode))
    scene = replace(base.scene, hand=hand, **{name: getattr(cond, name) for name in CONDITION_FIELDS})
    return replace(base, scene=scene)


def episode_with_moves(
    moves: int, grasp: str = "oriented", tilt_range_deg: tuple[float, float] | None = None
) -> EpisodeConfig:
    """
    The scripted episode's defaults with ``moves`` moves of the hand.

    :param moves: Straight moves of the hand's path before the offer
    :param grasp: ``"oriented"`` (the gripper orients to the perceived cup, the default) or ``"fixed"`` (the fixed
        side grasp along world +x)
    :param tilt_range_deg: The cup's tilt range (degrees); ``None`` for the episode's default
    """
    if grasp not in GRASPS:
        raise ValueError(f"unknown grasp {grasp!r}; accepted: {', '.join(GRASPS)}")
    default = EpisodeConfig()
    tilt = default.scene.hand.tilt_range_deg if tilt_range_deg is None else (tilt_range_deg[0], tilt_range_deg[1])
    hand = replace(default.scene.hand, n_moves=moves, tilt_range_deg=tilt)
    return EpisodeConfig(scene=SceneConfig(horizon=default.scene.horizon, hand=hand), orient_to_cup=grasp == "oriented")


__all__ = [
    "BLUE",
    "CAMERAS",
    "CONDITIONS",
    "GRASPS",
    "RED",
    "TASKS",
    "camera_anywhere",
    "episode_for",
    "episode_with_moves",
    "task_episode",
    "v0_episode",
    "v1_episode",
    "v2_episode",
]
