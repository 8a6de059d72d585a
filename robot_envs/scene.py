"""The human-to-robot cup handover scene: a UR5e on a table, a black cup held by the operator's hand, a fixed
RGB-D camera at the robot's right side.

Paper: Sec. III-A (Fig. 1) and Sec. IV (the EPSON arm, the Kinect V2 about 1.3 m high at the robot's right
side, the black cup handed over by an operator).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import cv2
import mujoco
import numpy as np
from numpy.typing import NDArray
from robosuite.controllers import load_composite_controller_config, load_part_controller_config
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.objects import CompositeObject
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import array_to_string, find_elements
from robosuite.utils.observables import Observable, sensor

from robot_envs.hand import HandScript, HumanMotion
from robot_envs.perception.camera import Frame
from robot_envs.perception.detector import CupDetector, NotFound, ShapeCupDetector, detector_for_colour
from robot_envs.perception.geometry import (
    CameraIntrinsics,
    FloatArray,
    image_angle,
    look_at_extrinsic,
    project,
    rot_y,
)
from robot_envs.perception.noise import SensorNoise
from robot_envs.perception.pipeline import CupPose, Orientation, PipelineConfig, perceive
from robot_envs.perception.renderer import RenderQuality, RgbdRenderer
from robot_envs.validation import check_field_types, check_int, check_non_negative, check_positive

Vec3 = tuple[float, float, float]
#: The name prefixes of the robot's own geoms in robosuite's model (arm, gripper, mount): the self-filter's parts
ROBOT_GEOM_PREFIXES = ("robot0_", "gripper0_", "fixed_mount0_")
#: ``RegionCupDetector.bump_ratio`` of a scene with the self-filter on: a region this much wider than its sides, on
#: one side, carries the cup's handle seen end-on
HANDLE_BUMP_RATIO = 1.15
#: How far beyond the operator's region perception still takes an object for the cup, metres
WORKSPACE_MARGIN = 0.12
#: The operator's cup held upright, world frame (columns: the object's X, Y, Z axes). The robot faces world +x
#: from its base; the cup's axis (Y) points up, its handle (Z) away from the robot, and X along world +y. The
#: default camera, at the robot's right side (-y), sees its front (Eq. 1's P): the layout is the world's, not the
#: camera's.
UPRIGHT_CUP_IN_WORLD: FloatArray = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
# robosuite 1.5.2 has no IK for the UR5e, and its JOINT_VELOCITY controller fails to build
ARM_CONTROLLERS = ("OSC_POSE", "OSC_POSITION", "JOINT_POSITION")


@dataclass(frozen=True)
class CameraConfig:
    """
    The fixed RGB-D camera (a Kinect V2 stand-in).

    :param name: MuJoCo camera name
    :param width: image width in pixels
    :param height: image height in pixels
    :param fovy_deg: vertical field of view in degrees (the Kinect V2 depth camera: 60, colour: 54)
    :param position: camera position in the world, metres: at the robot's right side (-y), 1.3 m above the floor
    :param look_at: the point the optical axis passes through; at the camera's height the camera is level,
        which makes the paper's Eq. (1) exact for a cup held upright
    """

    name: str = "kinect"
    width: int = 640
    height: int = 480
    fovy_deg: float = 60.0
    position: Vec3 = (0.05, -0.95, 1.30)
    look_at: Vec3 = (0.05, 0.0, 1.30)

    def __post_init__(self) -> None:
        check_field_types(self)
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise ValueError(f"camera size must be 16..4096 pixels a side, got {self.width}x{self.height}")
        if not (1.0 < self.fovy_deg < 170.0):
            raise ValueError(f"fovy_deg must lie in (1, 170) degrees, got {self.fovy_deg}")
        if np.linalg.norm(np.subtract(self.look_at, self.position)) < 1e-6:
            raise ValueError("look_at must differ from position")

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics.from_fovy(self.fovy_deg, self.width, self.height)

    @property
    def extrinsic(self) -> FloatArray:
        """The camera-to-world matrix of Eq. (2) (OpenCV axes), as the scene places the camera."""
        return look_at_extrinsic(self.position, self.look_at)


#: The default camera's mirror image: at the robot's left side (+y), level, looking at the operator from behind
#: the cup (it sees the cup's back, its handle on the other side of the axis)
LEFT_CAMERA = CameraConfig(position=(0.05, 0.95, 1.30), look_at=(0.05, 0.0, 1.30))


@dataclass(frozen=True)
class CupConfig:
    """
    The black cup: a cylinder with a handle on the side facing away from the robot (object +Z), so that its
    orientation shows in the image. Sized for the UR5e's Robotiq 85 gripper (85 mm opening).

    :param radius: cylinder radius, metres
    :param half_height: half the cylinder's height, metres (the long side, the object's Y axis)
    :param mass: kg
    :param friction: MuJoCo (sliding, torsional, rolling) friction of the cup's geoms
    :param rgba: colour of body and handle
    :param band_rgba: a second colour: a band around the middle third of the body (seen, never touched: it adds no
        mass and no contact); None: one colour
    """

    radius: float = 0.035
    half_height: float = 0.055
    mass: float = 0.15
    friction: Vec3 = (1.5, 0.01, 0.0001)
    rgba: tuple[float, float, float, float] = (0.03, 0.03, 0.03, 1.0)
    band_rgba: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        check_field_types(self)
        if not (0.01 <= self.radius <= 0.0425):
            raise ValueError(f"cup radius must be 0.01..0.0425 m (the gripper opens 85 mm), got {self.radius}")
        if not (self.half_height > self.radius):
            raise ValueError(f"half_height ({self.half_height}) must exceed the radius: the long side defines Y")
        check_positive("mass", self.mass, "mass in kg")
        for name in ("rgba", "band_rgba"):
            value = getattr(self, name)
            if value is not None and (len(value) != 4 or not all(0.0 <= c <= 1.0 for c in value)):
                raise ValueError(f"{name} must be 4 numbers (red, green, blue, alpha) in 0..1, got {value}")
        for name, value in zip(("sliding", "torsional", "rolling"), self.friction, strict=True):
            check_non_negative(f"friction ({name})", value)


@dataclass(frozen=True)
class HandConfig:
    """
    The operator's hand: a mocap body welded to the cup, following a random path of moves and pauses.

    :param region_low: lower corner of the box in which the cup's centre moves, world frame, metres
    :param region_high: upper corner of that box
    :param tilt_range_deg: range of the cup's tilt about world y, towards (+) or away from the robot's base; seen
        from the default camera, the image angle theta
    :param yaw_range_deg: range of the cup's turn about its own axis (object Y)
    :param n_moves: straight moves in an episode's path
    :param speed_range: (min, max) speed of a move, m/s
    :param pause_range: (min, max) duration of the pauses between moves, seconds
    :param retract: where the hand goes after letting go, relative to where it was, world frame, metres
    :param retract_speed: m/s
    :param weld_solref: MuJoCo solref of the weld between hand and cup (its softness lets the wrist sensor
        feel the operator's pull while both hold the cup)
    :param motion: a person's reach instead of the random straight moves (:class:`~robot_envs.hand.HumanMotion`):
        from its rest pose to a handover location in the region, with sway and tremor (``n_moves``,
        ``speed_range`` and ``pause_range`` then do not apply); None (default): the v1 path
    """

    region_low: Vec3 = (-0.02, -0.12, 1.08)
    region_high: Vec3 = (0.14, 0.12, 1.24)
    tilt_range_deg: tuple[float, float] = (-35.0, 35.0)
    yaw_range_deg: tuple[float, float] = (-20.0, 20.0)
    n_moves: int = 3
    speed_range: tuple[float, float] = (0.02, 0.06)
    pause_range: tuple[float, float] = (0.5, 2.0)
    retract: Vec3 = (0.15, 0.0, -0.12)
    retract_speed: float = 0.10
    weld_solref: tuple[float, float] = (0.02, 1.0)
    motion: HumanMotion | None = None

    def __post_init__(self) -> None:
        check_field_types(self)
        if np.any(np.asarray(self.region_low) > np.asarray(self.region_high)):
            raise ValueError(f"region_low {self.region_low} must not exceed region_high {self.region_high}")
        check_int("n_moves", self.n_moves, minimum=0)
        for name in ("tilt_range_deg", "yaw_range_deg", "speed_range", "pause_range"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ValueError(f"{name} must be (min, max) with min <= max, got {(lo, hi)}")
        if self.speed_range[0] <= 0 or self.retract_speed <= 0:
            raise ValueError("hand speeds must be > 0 m/s")
        if self.pause_range[0] < 0:
            raise ValueError(f"pauses must last >= 0 s, got {self.pause_range}")


@dataclass(frozen=True)
class Distractor:
    """
    An object in view that is not the cup: seen by the camera, touched by nothing (no contacts).

    :param shape: MuJoCo geom type: ``"box"``, ``"cylinder"`` or ``"sphere"``
    :param size: MuJoCo's size of that shape: half sides (box), radius and half height (cylinder), radius (sphere)
    :param position: its centre, world frame, metres
    :param rgba: its colour, 0..1 per channel
    """

    shape: str
    size: tuple[float, ...]
    position: Vec3
    rgba: tuple[float, float, float, float] = (0.03, 0.03, 0.03, 1.0)

    def __post_init__(self) -> None:
        check_field_types(self)
        sizes = {"box": 3, "cylinder": 2, "sphere": 1}
        if self.shape not in sizes:
            raise ValueError(f"unknown distractor shape {self.shape!r}; accepted: {', '.join(sizes)}")
        if len(self.size) != sizes[self.shape] or min(self.size) <= 0:
            raise ValueError(f"a {self.shape} takes {sizes[self.shape]} sizes > 0 (metres), got {self.size}")


def look_alikes(rgba: tuple[float, float, float, float] = (0.03, 0.03, 0.03, 1.0)) -> tuple[Distractor, ...]:
    """
    Objects of the cup's colour in view, outside the operator's space: a cylinder of the cup's size on a shelf
    nearer the camera than the operator (larger in the image than the cup), a box on the table, a ball behind
    the operator's region.

    :param rgba: their colour (the default cup's black)
    """
    return (
        Distractor("cylinder", (0.035, 0.055), (0.45, -0.25, 1.20), rgba),
        Distractor("box", (0.08, 0.08, 0.005), (0.45, -0.25, 1.14), (0.6, 0.6, 0.6, 1.0)),  # the shelf
        Distractor("box", (0.06, 0.03, 0.03), (0.20, 0.10, 0.83), rgba),
        Distractor("sphere", (0.035,), (0.30, 0.18, 1.30), rgba),
    )


@dataclass(frozen=True)
class SceneConfig:
    """
    Everything that configures :class:`CupHandoverScene`.

    :param robot: robosuite robot name (a 6-DOF arm; the paper's is a 6-DOF EPSON)
    :param arm_controller: the arm part of robosuite's BASIC composite controller, one of
        :data:`ARM_CONTROLLERS`; ``OSC_POSE`` and ``OSC_POSITION`` take end-effector deltas
    :param control_freq: policy steps per simulated second
    :param control_every: run robosuite's robot controllers (the arm's OSC, the gripper's) on every this many
        physics substeps of 2 ms, holding their commands in between (a zero-order hold). robosuite runs them on
        every substep (1); on the CPU that is 0.5 ms of Python per substep, four times the physics. The arm's OSC
        has a bandwidth of about 2 Hz (kp 150), so torques updated at 100 Hz (5) track the same motion
        (docs/modules/robot.md, "Speed", gives the measured difference)
    :param horizon: steps per episode; reaching it is a truncation, never a termination
    :param table_full_size: table (length, width, thickness), metres
    :param table_height: height of the table top above the floor, metres
    :param target_spot: (x, y) of the spot on the table where the cup must be put, world frame, metres
    :param target_radius: radius of the spot's disc, metres
    :param camera: the RGB-D camera
    :param cup: the cup
    :param hand: the operator's hand and its path
    :param noise: the sensor noise model of :meth:`CupHandoverScene.perceive` (off by default)
    :param render_quality: what the renderer draws (shadows, reflections, anti-aliasing)
    :param robot_init_noise: magnitude of the robot's initial joint noise, radians (0: the same start every time)
    :param distractors: objects in view that are not the cup (:func:`look_alikes`, for example)
    :param detector: how :meth:`CupHandoverScene.perceive` finds the cup: ``"colour"`` (default: by its colour,
        :func:`~robot_envs.perception.detector.detector_for_colour`; a dark or saturated cup) or ``"shape"`` (any
        colour, by its shape and depth in the operator's space:
        :class:`~robot_envs.perception.detector.ShapeCupDetector`)
    :param depth_edge: :meth:`CupHandoverScene.perceive` splits the detector's regions at depth jumps larger than
        this (m; :class:`~robot_envs.perception.PipelineConfig`); None (default): off
    :param self_filter: :meth:`CupHandoverScene.perceive` leaves out the pixels of the robot itself (its arm, gripper
        and mount drawn from its model at its joint state: :meth:`CupHandoverScene.robot_pixels`;
        :class:`~robot_envs.perception.PipelineConfig`)
    :param orientation: where :meth:`CupHandoverScene.perceive` reads the cup's orientation from:
        ``"image"`` (the paper's Eq. 1, for a level camera seeing the cup side-on) or ``"depth"`` (the cup's axis
        in 3-D from the depth image, for a camera anywhere; :class:`~robot_envs.perception.PipelineConfig`)
    """

    robot: str = "UR5e"
    arm_controller: str = "OSC_POSE"
    control_freq: int = 20
    control_every: int = 5
    horizon: int = 1200
    table_full_size: Vec3 = (0.8, 0.8, 0.05)
    table_height: float = 0.8
    target_spot: tuple[float, float] = (0.0, 0.25)
    target_radius: float = 0.05
    camera: CameraConfig = field(default_factory=CameraConfig)
    cup: CupConfig = field(default_factory=CupConfig)
    hand: HandConfig = field(default_factory=HandConfig)
    noise: SensorNoise = field(default_factory=SensorNoise)
    render_quality: RenderQuality = field(default_factory=RenderQuality)
    robot_init_noise: float = 0.0
    distractors: tuple[Distractor, ...] = ()
    orientation: Orientation = "image"
    depth_edge: float | None = None
    detector: Literal["colour", "shape"] = "colour"
    self_filter: bool = False

    def __post_init__(self) -> None:
        check_field_types(self)
        if self.arm_controller not in ARM_CONTROLLERS:
            raise ValueError(f"unknown arm_controller {self.arm_controller!r}; accepted: {', '.join(ARM_CONTROLLERS)}")
        if not (1 <= self.control_freq <= 500):
            raise ValueError(f"control_freq must be 1..500 Hz, got {self.control_freq}")
        check_int("horizon", self.horizon, minimum=1)
        check_int("control_every", self.control_every, minimum=1)
        check_non_negative("robot_init_noise", self.robot_init_noise, "joint noise in radians")
        self._check_camera_sees_the_operator()

    def _check_camera_sees_the_operator(self, min_depth: float = 0.2) -> None:
        # the camera only observes: any pose works from which the cup is in view wherever the operator holds it
        cam, reach = self.camera, math.hypot(self.cup.radius, self.cup.half_height)
        low, high = np.asarray(self.hand.region_low) - reach, np.asarray(self.hand.region_high) + reach
        corners = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])])
        uvz = project(corners, cam.intrinsics, cam.extrinsic)
        for corner, (u, v, z) in zip(corners, uvz, strict=True):
            if z <= 0.0:
                where = f"{-z:.2f} m behind the camera"
            elif z < min_depth:
                where = f"only {z:.2f} m in front of the camera (nearer than {min_depth} m)"
            elif not (0.0 <= u <= cam.width and 0.0 <= v <= cam.height):
                where = f"at pixel ({u:.0f}, {v:.0f}), outside the {cam.width}x{cam.height} image"
            else:
                continue
            raise ValueError(
                f"the camera at {cam.position} looking at {cam.look_at} does not see the whole operator region: its "
                f"corner {tuple(round(float(c), 3) for c in corner)} (hand.region_low/high widened by the cup's size) "
                f"lies {where}. Move or turn the camera, widen fovy_deg, or shrink the region."
            )


def look_at_quat(position: FloatArray, target: FloatArray) -> FloatArray:
    """MuJoCo (w, x, y, z) quaternion of a camera at ``position`` looking at ``target`` with world +z up."""
    # MuJoCo's camera looks along its -z with +y up the image: OpenCV's axes with y and z flipped
    return mat_to_quat(look_at_extrinsic(position, target)[:3, :3] @ np.diag([1.0, -1.0, -1.0]))


def mat_to_quat(mat: FloatArray) -> FloatArray:
    """MuJoCo (w, x, y, z) quaternion of a rotation matrix."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(mat, dtype=np.float64).reshape(-1))
    return quat


def rotation_vector(mat: FloatArray) -> FloatArray:
    """The rotation vector (axis times angle, the angle in [-pi, pi]) of a rotation matrix."""
    # MuJoCo's conversions: 3.5 us against scipy Rotation's 84 us; the episode pays it on every tick
    vec = np.zeros(3)
    mujoco.mju_quat2Vel(vec, mat_to_quat(mat), 1.0)
    return vec


def make_cup(config: CupConfig) -> CompositeObject:
    """
    The cup as a robosuite composite object whose body frame is the paper's object frame (Fig. 1): origin at the
    cylinder's centre, Y along its axis, Z towards the handle (away from the robot), X = Y x Z.
    """
    r, h = config.radius, config.half_height
    bar = 0.005  # half thickness of the handle's bars
    reach = 0.025  # how far the handle stands out from the wall
    grip_h = 0.6 * h  # half the handle's height
    # cylinder axis (MuJoCo's local z) turned onto the object's Y: rotation of -90 degrees about X
    axis_quat = [math.cos(-math.pi / 4), math.sin(-math.pi / 4), 0.0, 0.0]
    volume = math.pi * r * r * 2 * h
    return CompositeObject(
        name="cup",
        total_size=[r, h, r + reach + bar],
        geom_types=["cylinder", "box", "box", "box"],
        geom_sizes=[[r, h], [bar, grip_h + bar, bar], [bar, bar, reach / 2], [bar, bar, reach / 2]],
        geom_locations=[
            [0.0, 0.0, 0.0],
            [0.0, 0.0, r + reach],
            [0.0, grip_h, r + reach / 2],
            [0.0, -grip_h, r + reach / 2],
        ],
        geom_quats=[axis_quat, None, None, None],
        geom_names=["body", "handle_bar", "handle_top", "handle_bottom"],
        geom_rgbas=[list(config.rgba)] * 4,
        geom_frictions=[list(config.friction)] * 4,
        # condim 4 adds torsional friction: without it two finger pads hold the cup like a frictionless hinge and a
        # gripped cup swings about the pads' line under its own weight
        geom_condims=[4] * 4,
        density=config.mass / volume,  # the handle adds a few grams
        locations_relative_to_center=True,
        joints="default",
    )


class CupHandoverScene(ManipulationEnv):
    """
    A UR5e with its Robotiq 85 gripper on a table; the operator's hand holds a black cup in the air in front of
    the robot, moves it along a random path with pauses, and lets go of it when told (:meth:`release`).

    The hand is a mocap body welded to the cup: while the weld is on, the robot's wrist force sensor feels the
    operator's pull; :meth:`release` switches it off and the hand withdraws. Hand path, cup position, tilt and
    yaw come from ``self.rng``, which ``reset(seed=...)`` reseeds, so a seed reproduces an episode. Reaching
    ``horizon`` steps sets ``info["truncated"]``; the scene never terminates an episode itself.

    No camera observation is rendered by a step; :meth:`perceive` renders the RGB-D camera and runs the pose
    pipeline on demand.

    Rewards: the scene's own reward is 0 (the task env built on it defines the task's reward).

    :param config: the scene configuration
    :param has_renderer: open an on-screen viewer (needs a display)
    :param seed: seed of the first episode's randomisation
    """

    def __init__(self, config: SceneConfig | None = None, has_renderer: bool = False, seed: int | None = None) -> None:
        self.config = config if config is not None else SceneConfig()
        cfg = self.config
        controller = load_composite_controller_config(controller="BASIC", robot=cfg.robot)
        # BASIC's config is written for a humanoid (left arm, torso, head, base, legs): robosuite drops the parts a
        # single fixed-base arm lacks, with a WARNING each. The arm is the robot's one part; its gripper rides in it.
        arm = controller["body_parts"]["right"]
        controller["body_parts"] = {"right": arm}
        if cfg.arm_controller != arm["type"]:
            # robosuite's default part config of that controller, with the BASIC config's gripper
            part = load_part_controller_config(default_controller=cfg.arm_controller)
            part["gripper"] = arm["gripper"]
            controller["body_parts"]["right"] = part
        self._hand_script = HandScript(np.zeros(3))
        self._tilt_deg = 0.0
        self._yaw_deg = 0.0
        self._renderer: RgbdRenderer | None = None
        self._substep = 0  # physics substeps since the step began (see _pre_action)
        self._cup_detector: CupDetector | None = None
        #: generator of the sensor noise of :meth:`perceive`, apart from ``rng`` so that perceiving does not change
        #: the next episode's scene; ``reset(seed=...)`` reseeds it too
        self.noise_rng = np.random.default_rng(None if seed is None else [seed, 1])
        self.cup = make_cup(cfg.cup)
        init_noise = {"magnitude": cfg.robot_init_noise, "type": "gaussian"} if cfg.robot_init_noise > 0 else None
        super().__init__(
            robots=cfg.robot,
            controller_configs=controller,
            gripper_types="default",
            initialization_noise=init_noise,
            use_camera_obs=False,
            has_renderer=has_renderer,
            has_offscreen_renderer=True,
            render_camera=cfg.camera.name if has_renderer else None,
            control_freq=cfg.control_freq,
            horizon=cfg.horizon,
            ignore_done=True,  # the time limit is reported as a truncation in info, not as done
            hard_reset=False,  # a reset re-samples the scene without rebuilding the model
            camera_names=cfg.camera.name,
            camera_heights=cfg.camera.height,
            camera_widths=cfg.camera.width,
            renderer="mjviewer",
            seed=seed,
        )

    # ------------------------------------------------------------------ robosuite template hooks
    def _load_model(self) -> None:
        super()._load_model()
        cfg = self.config
        robot_model = self.robots[0].robot_model
        robot_model.set_base_xpos(robot_model.base_xpos_offset["table"](cfg.table_full_size[0]))
        arena = TableArena(table_full_size=cfg.table_full_size, table_offset=(0.0, 0.0, cfg.table_height))
        arena.set_origin([0, 0, 0])
        cam_pos = np.asarray(cfg.camera.position, dtype=np.float64)
        quat = look_at_quat(cam_pos, np.asarray(cfg.camera.look_at, dtype=np.float64))
        arena.set_camera(cfg.camera.name, cam_pos, quat, camera_attribs={"fovy": f"{cfg.camera.fovy_deg:.6g}"})
        self.model = ManipulationTask(mujoco_arena=arena, mujoco_robots=[robot_model], mujoco_objects=[self.cup])
        self._add_cup_material()
        self._add_hand_and_weld()
        self._add_target_spot()
        self._add_distractors()

    def _add_cup_material(self) -> None:
        # matt: MuJoCo's default specular (0.5) would put white highlights on the cup
        rgba = array_to_string(self.config.cup.rgba)
        self.model.asset.append(
            ET.Element("material", name="cup_matt", rgba=rgba, specular="0", shininess="0", reflectance="0")
        )
        for name in self.cup.visual_geoms:
            geom = find_elements(self.model.worldbody, tags="geom", attribs={"name": name}, return_first=True)
            if geom is not None:
                geom.set("material", "cup_matt")
                geom.attrib.pop("rgba", None)
        band = self.config.cup.band_rgba
        if band is not None:  # a visual cylinder just outside the body's middle third: no mass, no contact
            self.model.asset.append(
                ET.Element("material", name="cup_band", rgba=array_to_string(band), specular="0", shininess="0")
            )
            cup = self.config.cup
            body = find_elements(self.model.worldbody, tags="body", attribs={"name": self.cup.root_body}, return_first=True)
            attrs = {
                "name": "cup_band",
                "type": "cylinder",
                "size": array_to_string([cup.radius + 0.0008, cup.half_height / 3]),
                "quat": array_to_string([math.cos(-math.pi / 4), math.sin(-math.pi / 4), 0.0, 0.0]),
                "material": "cup_band",
                "contype": "0",
                "conaffinity": "0",
                "group": "1",
                "mass": "0",
            }
            body.append(ET.Element("geom", **attrs))

    def _add_hand_and_weld(self) -> None:
        cfg = self.config
        h = cfg.cup.half_height
        palm_half = 0.012
        self._cup_in_hand = np.array([0.0, h + palm_half, 0.0])  # cup centre in the hand frame (object axes)
        skin = "0.87 0.68 0.55 1"
        hand = ET.Element("body", name="operator_hand", mocap="true", pos="0 0 1.2")
        # palm under the cup's bottom, forearm leaving away from the robot (+Z) and down (-Y): clear of the grip,
        # and clear of the cup's silhouette in the camera (it starts beyond the cup's radius and below its bottom)
        palm = ET.SubElement(hand, "geom", name="hand_palm", type="box", size=f"0.048 {palm_half} 0.05")
        forearm = ET.SubElement(
            hand, "geom", name="hand_forearm", type="capsule", fromto="0 -0.03 0.078 0 -0.18 0.28", size="0.028"
        )
        for geom in (palm, forearm):
            geom.set("rgba", skin)
            geom.set("group", "1")
            geom.set("contype", "1")
            geom.set("conaffinity", "1")
        self.model.worldbody.append(hand)
        solref = array_to_string(cfg.hand.weld_solref)
        relpose = array_to_string([*self._cup_in_hand, 1.0, 0.0, 0.0, 0.0])
        self.model.equality.append(
            ET.Element(
                "weld", name="hand_grip", body1="operator_hand", body2=self.cup.root_body, relpose=relpose, solref=solref
            )
        )
        # the weld holds the cup; palm and cup must not also push each other apart
        self.model.contact.append(ET.Element("exclude", body1="operator_hand", body2=self.cup.root_body))

    def _add_distractors(self) -> None:
        for i, obj in enumerate(self.config.distractors):
            name = f"distractor{i}"
            self.model.asset.append(
                ET.Element("material", name=name, rgba=array_to_string(obj.rgba), specular="0", shininess="0")
            )
            # seen, never touched: they test what the camera finds, not the arm's path
            geom = ET.Element(
                "geom", name=name, type=obj.shape, pos=array_to_string(obj.position), size=array_to_string(obj.size)
            )
            geom.attrib.update(material=name, contype="0", conaffinity="0", group="1")
            self.model.worldbody.append(geom)

    def _add_target_spot(self) -> None:
        cfg = self.config
        x, y = cfg.target_spot
        spot = ET.Element(
            "geom",
            name="target_spot",
            type="cylinder",
            pos=array_to_string([x, y, cfg.table_height + 0.0005]),
            size=f"{cfg.target_radius} 0.0005",
            rgba="0.1 0.7 0.2 1",
            contype="0",
            conaffinity="0",
            group="1",
        )
        self.model.worldbody.append(spot)

    def _initialize_sim(self, xml_string: str | None = None) -> None:
        super()._initialize_sim(xml_string)
        cam = self.config.camera
        vis = self.sim.model._model.vis
        vis.global_.offwidth = max(vis.global_.offwidth, cam.width)
        vis.global_.offheight = max(vis.global_.offheight, cam.height)
        vis.quality.offsamples = self.config.render_quality.msaa_samples
        # cylinders are drawn as prisms of numslices sides; MuJoCo's 28 leave a silhouette that turns with the cup
        vis.quality.numslices = max(vis.quality.numslices, self.config.render_quality.cylinder_slices)

    def _setup_references(self) -> None:
        super()._setup_references()
        m = self.sim.model._model
        self._cup_body_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, self.cup.root_body)
        self._cup_qpos_addr = m.jnt_qposadr[m.body_jntadr[self._cup_body_id]]
        self._cup_qvel_addr = m.jnt_dofadr[m.body_jntadr[self._cup_body_id]]
        self._hand_body_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "operator_hand")
        self._hand_mocap_id = m.body_mocapid[self._hand_body_id]
        self._weld_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, "hand_grip")
        self._camera_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, self.config.camera.name)
        self._hand_geom_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("hand_palm", "hand_forearm")]
        # the robot's own geoms, for the self-filter: the arm's links, its gripper and its mount
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) or "" for i in range(m.ngeom)]
        self._self_geom_ids = frozenset(i for i, n in enumerate(names) if n.startswith(ROBOT_GEOM_PREFIXES))
        robot = self.robots[0]
        arm = robot.arms[0]
        pads = robot.gripper[arm].important_geoms
        self._pad_geom_ids = tuple(
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, pads[side][0]) for side in ("left_fingerpad", "right_fingerpad")
        )
        driver = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, robot.gripper[arm].joints[0])
        self._finger_qpos_addr = int(m.jnt_qposadr[driver])
        self._force_sensor_site = m.sensor_objid[
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, robot.gripper[arm].important_sensors["force_ee"])
        ]

    def _setup_observables(self) -> OrderedDict[str, Observable]:
        observables = super()._setup_observables()

        # ground truth of the cup and the hand (privileged: a task env that learns from the camera drops these)
        @sensor(modality="object")
        def cup_pos(obs_cache: dict[str, Any]) -> FloatArray:
            return np.array(self.sim.data.body_xpos[self._cup_body_id])

        @sensor(modality="object")
        def cup_quat(obs_cache: dict[str, Any]) -> FloatArray:
            return np.array(self.sim.data.body_xquat[self._cup_body_id])

        @sensor(modality="object")
        def hand_holds_cup(obs_cache: dict[str, Any]) -> FloatArray:
            return np.array([float(self.hand_holds_cup)])

        for s in (cup_pos, cup_quat, hand_holds_cup):
            observables[s.__name__] = Observable(name=s.__name__, sensor=s, sampling_rate=self.control_freq)
        return observables

    def reset(self, seed: int | None = None) -> OrderedDict[str, Any]:
        """
        Start an episode; with ``seed``, the episode's hand path, cup pose, tilt and yaw (and the robot's initial
        joint noise) are a function of the seed alone.

        :param seed: reseeds ``self.rng`` before sampling the scene
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.noise_rng = np.random.default_rng([seed, 1])
            for robot in self.robots:
                robot.rng = self.rng
        return super().reset()

    def _reset_internal(self) -> None:
        super()._reset_internal()
        cfg = self.config.hand
        rng = self.rng
        self._tilt_deg = float(rng.uniform(*cfg.tilt_range_deg))
        self._yaw_deg = float(rng.uniform(*cfg.yaw_range_deg))
        self._cup_rot = self._cup_rotation_for(self._tilt_deg, self._yaw_deg)
        self._hand_rot = self._cup_rot  # the hand frame has the object's axes
        offset = self._hand_rot @ self._cup_in_hand
        low, high = np.asarray(cfg.region_low) - offset, np.asarray(cfg.region_high) - offset
        if cfg.motion is None:
            script = HandScript.random(rng, low, high, cfg.n_moves, cfg.speed_range, cfg.pause_range)
        else:
            script = HandScript.human(rng, cfg.motion, low, high, np.asarray(cfg.motion.rest) - offset)
        self._hand_script = script
        data = self.sim.data._data
        data.mocap_quat[self._hand_mocap_id] = mat_to_quat(self._hand_rot)
        self._apply_hand()
        self._place_cup_in_hand()
        data.eq_active[self._weld_id] = 1
        self.sim.forward()
        if self._renderer is not None:
            self._renderer.invalidate_roi()

    def _cup_rotation_for(self, tilt_deg: float, yaw_deg: float) -> FloatArray:
        # laid out in the world, whatever the camera: upright, tilted about world y, turned about its own axis
        return rot_y(-math.radians(tilt_deg)) @ UPRIGHT_CUP_IN_WORLD @ rot_y(math.radians(yaw_deg))

    def _apply_hand(self) -> None:
        self.sim.data._data.mocap_pos[self._hand_mocap_id] = self._hand_script.position()

    def _place_cup_in_hand(self) -> None:
        data = self.sim.data._data
        pos = self._hand_script.position() + self._hand_rot @ self._cup_in_hand
        a = self._cup_qpos_addr
        data.qpos[a : a + 3] = pos
        data.qpos[a + 3 : a + 7] = mat_to_quat(self._cup_rot)
        data.qvel[self._cup_qvel_addr : self._cup_qvel_addr + 6] = 0.0

    def _pre_action(self, action: NDArray[np.float64], policy_step: bool = False) -> None:
        # robosuite calls this on every physics substep, policy_step on the first of each step
        if policy_step:
            self._substep = 0
        if self._substep % self.config.control_every == 0:
            super()._pre_action(action, policy_step)  # between these, MuJoCo keeps the last ctrl (zero-order hold)
        self._substep += 1
        self._hand_script.advance(self.model_timestep)
        self._apply_hand()

    def _update_observables(self, force: bool = False) -> None:
        # robosuite visits every observable after each physics substep; all of ours sample at the control rate,
        # i.e. after a step's last substep, so only that visit is made (the same values, 24 fewer visits a step)
        if force or self._substep >= int(self.control_timestep / self.model_timestep):  # robosuite's loop count
            super()._update_observables(force=True)

    def _post_action(self, action: NDArray[np.float64]) -> tuple[float, bool, dict[str, Any]]:
        reward, done, info = super()._post_action(action)
        info["truncated"] = self.timestep >= self.horizon
        return reward, done, info

    def close(self) -> None:
        """Free the simulation and its render context."""
        ctx = getattr(self.sim, "_render_context_offscreen", None) if self.sim is not None else None
        if ctx is not None:
            # robosuite frees the MuJoCo render context in whichever GL context is current; with several scenes
            # in one process that would delete another scene's buffers, so make this scene's current first
            ctx.gl_ctx.make_current()
        self._renderer = None
        super().close()

    def reward(self, action: NDArray[np.float64] | None = None) -> float:
        """The scene has no task reward of its own: 0."""
        return 0.0

    def _check_success(self) -> bool:
        """robosuite's success hook: :attr:`cup_placed`."""
        return self.cup_placed

    # ------------------------------------------------------------------ accessors for controllers and task envs
    @property
    def cup_placed(self) -> bool:
        """Whether the cup rests on the target spot, upright, released by the operator and by the gripper."""
        cup = self.cup_position
        x, y = self.config.target_spot
        on_spot = math.hypot(cup[0] - x, cup[1] - y) <= self.config.target_radius
        standing = abs(cup[2] - (self.config.table_height + self.config.cup.half_height)) < 0.01
        upright = self.cup_rotation[2, 1] > math.cos(math.radians(10.0))
        return bool(on_spot and standing and upright and not self.hand_holds_cup and not self.cup_grasped)

    @property
    def truncated(self) -> bool:
        """Whether the episode has reached its time limit (``horizon`` steps)."""
        return self.timestep >= self.horizon

    @property
    def hand(self) -> HandScript:
        """The hand's script: ``pause()``, ``resume()``, ``hold()``, ``move_to(target, speed)``."""
        return self._hand_script

    @property
    def hand_position(self) -> FloatArray:
        """The hand frame's origin (palm centre), world frame, metres."""
        return np.array(self.sim.data._data.xpos[self._hand_body_id])

    @property
    def hand_rotation(self) -> FloatArray:
        """The hand frame's orientation (the cup's axes while held), 3x3 world frame."""
        return np.array(self.sim.data._data.xmat[self._hand_body_id]).reshape(3, 3)

    @property
    def hand_geom_ids(self) -> tuple[int, ...]:
        """MuJoCo ids of the operator hand's collision geoms (palm, forearm), for contact checks."""
        return tuple(self._hand_geom_ids)

    @property
    def hand_holds_cup(self) -> bool:
        """Whether the operator still holds the cup (the weld between hand and cup is on)."""
        return bool(self.sim.data._data.eq_active[self._weld_id])

    def release(self) -> None:
        """The operator lets go of the cup (the weld goes off) and the hand withdraws by ``HandConfig.retract``."""
        self.sim.data._data.eq_active[self._weld_id] = 0
        cfg = self.config.hand
        self._hand_script.move_to(self._hand_script.position() + np.asarray(cfg.retract), cfg.retract_speed)

    def regrip(self) -> None:
        """The operator takes hold of the cup again where it is now (the weld goes back on at the current pose)."""
        data = self.sim.data._data
        cup_pos, cup_rot = self.cup_position, self.cup_rotation
        self._hand_rot = cup_rot
        self._hand_script = HandScript(cup_pos - cup_rot @ self._cup_in_hand)
        data.mocap_quat[self._hand_mocap_id] = mat_to_quat(cup_rot)
        self._apply_hand()
        data.eq_active[self._weld_id] = 1

    def set_hand_position(self, position: NDArray[np.float64] | tuple[float, float, float]) -> None:
        """
        Put the hand at ``position`` at once and hold it there (the cup goes with it while held). For tests and
        for scripted episodes; a smooth move is ``hand.move_to(target, speed)``.

        :param position: the hand frame's new origin, world frame, metres
        """
        self._hand_script = HandScript(np.asarray(position, dtype=np.float64))
        self._apply_hand()
        if self.hand_holds_cup:
            self._place_cup_in_hand()
        self.sim.forward()

    @property
    def cup_position(self) -> FloatArray:
        """Ground truth: the cup's geometric centre, world frame, metres."""
        return np.array(self.sim.data._data.xpos[self._cup_body_id])

    @property
    def cup_rotation(self) -> FloatArray:
        """Ground truth: the cup's orientation ``^w_o R`` (the object frame of Fig. 1), 3x3."""
        return np.array(self.sim.data._data.xmat[self._cup_body_id]).reshape(3, 3)

    @property
    def cup_tilt_deg(self) -> float:
        """The sampled tilt of the cup about world y, degrees (from the default camera: Eq. 1's theta, before perspective)."""
        return self._tilt_deg

    @property
    def cup_yaw_deg(self) -> float:
        """The sampled turn of the cup about its own axis, degrees."""
        return self._yaw_deg

    @property
    def finger_gap(self) -> float:
        """
        Distance between the two finger pads' centres, metres: the gripper's opening, as a gripper's own position
        reading gives it (the Robotiq 85's pads come to about 16 mm closed on nothing, to the cup's diameter plus
        their thickness closed on it).
        """
        d = self.sim.data._data
        left, right = self._pad_geom_ids
        return float(np.linalg.norm(d.geom_xpos[left] - d.geom_xpos[right]))

    @property
    def finger_closure(self) -> float:
        """
        The gripper's driven finger joint (rad; 0 open, 0.8 the Robotiq 85's limit): the position a gripper reports.
        On the default cup's body the fingers stop at about 0.31, on its rim at 0.41-0.47; closed on nothing at
        0.49 when the fingertips meet and 0.66-0.73 when they slide past each other.
        """
        return float(self.sim.data._data.qpos[self._finger_qpos_addr])

    @property
    def cup_grasped(self) -> bool:
        """Whether both gripper fingers touch the cup (robosuite's grasp check)."""
        return bool(self._check_grasp(gripper=self.robots[0].gripper["right"], object_geoms=self.cup))

    def robot_pixels(self, frame: Frame, margin_px: int = 2, margin_m: float = 0.01) -> NDArray[np.bool_]:
        """
        The self-filter (``PipelineConfig.self_filter``): the pixels of ``frame`` that show the robot, as a real
        robot's self-filter finds them from its own model and joint state: the robot's geoms (its arm's links, its
        gripper, its mount) drawn alone from the camera, and the pixels kept whose measured depth is no nearer than
        the drawn robot there (an object in front of the robot, the cup, stays in the image).

        :param frame: A rendered frame or window
        :param margin_px: Pixels added round the robot's silhouette (each takes the nearest drawn depth round it)
        :param margin_m: How much nearer than the drawn robot a pixel may be and still count as the robot (m):
            the measured depth's noise
        """
        robot = self.rgbd_renderer.render_depth_of(self._self_geom_ids, frame.roi)
        if margin_px > 0:
            robot = np.asarray(cv2.erode(robot, np.ones((2 * margin_px + 1, 2 * margin_px + 1), np.uint8)), np.float32)
        depth = np.where(np.isfinite(frame.depth), frame.depth, np.inf)
        return np.isfinite(robot) & (depth >= robot - margin_m)

    @property
    def gripper_touches_cup(self) -> bool:
        """Whether any geom of the gripper touches the cup (a finger's first contact; robosuite's contact check)."""
        return bool(self.check_contact(self.robots[0].gripper["right"], self.cup))

    @property
    def eef_position(self) -> FloatArray:
        """The gripper's grip site (between the fingertips), world frame, metres."""
        return np.array(self.sim.data._data.site_xpos[self.robots[0].eef_site_id["right"]])

    @property
    def eef_rotation(self) -> FloatArray:
        """The grip site's orientation, 3x3 world frame (its Z is the approach direction)."""
        return np.array(self.sim.data._data.site_xmat[self.robots[0].eef_site_id["right"]]).reshape(3, 3)

    @property
    def gripper_hand_distance(self) -> float:
        """Smallest distance between a gripper geom and the hand's geoms, metres (<= 0: touching)."""
        m, d = self.sim.model._model, self.sim.data._data
        best = math.inf
        for name in self.robots[0].gripper["right"].contact_geoms:
            gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
            for hid in self._hand_geom_ids:
                best = min(best, mujoco.mj_geomDistance(m, d, gid, hid, 0.5, None))
        return best

    def wrist_force(self, frame: Literal["sensor", "eef", "world"] = "world") -> FloatArray:
        """
        The wrist force sensor's reading, newtons, rotated into ``frame``. MuJoCo's force sensor at the gripper
        mount reports the interaction force between the gripper (child) and the arm (parent), pointing from the
        gripper towards the arm. With nothing touching it reads about 1.5 N (the gripper's own weight: +z world
        with the gripper hanging below the wrist), so thresholds must be taken against the unloaded baseline.

        :param frame: ``"sensor"`` (the sensor site's axes), ``"eef"`` (the grip site's) or ``"world"``
        """
        return self._wrist_vector(self.robots[0].ee_force["right"], frame)

    def wrist_torque(self, frame: Literal["sensor", "eef", "world"] = "world") -> FloatArray:
        """The wrist torque sensor's reading, N m, rotated into ``frame`` (see :meth:`wrist_force`)."""
        return self._wrist_vector(self.robots[0].ee_torque["right"], frame)

    def _wrist_vector(self, value: FloatArray, frame: str) -> FloatArray:
        if frame not in ("sensor", "eef", "world"):
            raise ValueError(f"unknown frame {frame!r}; accepted: 'sensor', 'eef', 'world'")
        v = np.asarray(value, dtype=np.float64)
        if frame == "sensor":
            return v.copy()
        world = np.array(self.sim.data._data.site_xmat[self._force_sensor_site]).reshape(3, 3) @ v
        return world if frame == "world" else self.eef_rotation.T @ world

    @property
    def target_position(self) -> FloatArray:
        """Where the cup's centre is when it stands on the target spot, world frame, metres."""
        x, y = self.config.target_spot
        return np.array([x, y, self.config.table_height + self.config.cup.half_height])

    # ------------------------------------------------------------------ camera and perception
    @property
    def intrinsics(self) -> CameraIntrinsics:
        """The RGB-D camera's intrinsics."""
        return self.config.camera.intrinsics

    def camera_to_world(self) -> FloatArray:
        """Eq. (2): the camera's extrinsic matrix, OpenCV axes (robosuite's ``get_camera_extrinsic_matrix``)."""
        d = self.sim.data._data
        t = np.eye(4)
        t[:3, :3] = np.array(d.cam_xmat[self._camera_id]).reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        t[:3, 3] = d.cam_xpos[self._camera_id]
        return t

    @property
    def rgbd_renderer(self) -> RgbdRenderer:
        """The RGB-D renderer of the camera (created on first use)."""
        if self._renderer is None:
            self._renderer = RgbdRenderer(self.sim, self.config.camera.name, self.intrinsics, self.config.render_quality)
        return self._renderer

    def ground_truth_box(self) -> tuple[float, float, float]:
        """
        The "manual annotation" of Table II from the simulator: the cup centre projected into the image
        ``(C'_x, C'_y)`` and the image angle ``theta'`` of its projected axis (Fig. 2 convention), degrees.
        """
        t = self.camera_to_world()
        c = self.cup_position
        axis = self.cup_rotation[:, 1] * self.config.cup.half_height
        pts = project(np.stack([c, c + axis, c - axis]), self.intrinsics, t)
        return float(pts[0, 0]), float(pts[0, 1]), image_angle(pts[1, :2] - pts[2, :2])

    @property
    def workspace(self) -> tuple[Vec3, Vec3]:
        """
        Where perception looks for the cup: the operator's region widened by :data:`WORKSPACE_MARGIN` (the hand
        pulls and moves the cup beyond its path's box, the cup tilts in the grip), world frame, metres.
        """
        low = np.asarray(self.config.hand.region_low) - WORKSPACE_MARGIN
        high = np.asarray(self.config.hand.region_high) + WORKSPACE_MARGIN
        return (float(low[0]), float(low[1]), float(low[2])), (float(high[0]), float(high[1]), float(high[2]))

    @property
    def cup_detector(self) -> CupDetector:
        """
        The detector of this scene's cup (:func:`~robot_envs.perception.detector.detector_for_colour` of its
        colour); a ValueError says why for a cup of a colour it cannot tell from the scene.
        """
        if self._cup_detector is None:
            shape = self.config.detector == "shape"
            detector = ShapeCupDetector() if shape else detector_for_colour(self.config.cup.rgba)
            # with the robot's own pixels left out, a bump on one side of the cup's region is its handle
            self._cup_detector = replace(detector, bump_ratio=HANDLE_BUMP_RATIO) if self.config.self_filter else detector
        return self._cup_detector

    def perceive(
        self,
        noise: SensorNoise | None = None,
        rng: np.random.Generator | None = None,
        detector: CupDetector | None = None,
        use_roi: bool = True,
        full_frame_fallback: bool = True,
    ) -> CupPose | NotFound:
        """
        Render the RGB-D camera and run the pose pipeline (:func:`~robot_envs.perception.pipeline.perceive`, the
        scene being its camera) for this scene's cup: a :class:`~robot_envs.perception.CupPose` or a
        :class:`~robot_envs.perception.NotFound` with its reason.

        :param noise: sensor noise model; defaults to ``config.noise``
        :param rng: generator of the noise (default: ``self.noise_rng``)
        :param detector: the detector (default: :attr:`cup_detector`, the detector of the cup's colour)
        :param use_roi: render a window around the last detection instead of the full frame
        :param full_frame_fallback: on a miss in the window, retry on the full frame (off: keep the window, for a
            cup the gripper hides there)
        """
        cup = self.config.cup
        return perceive(
            self,
            noise=noise if noise is not None else self.config.noise,
            rng=rng if rng is not None else self.noise_rng,
            detector=detector if detector is not None else self.cup_detector,
            config=PipelineConfig(
                cup_radius=cup.radius,
                cup_half_height=cup.half_height,
                workspace=self.workspace,
                orientation=self.config.orientation,
                depth_edge=self.config.depth_edge,
                self_filter=self.config.self_filter,
            ),
            use_roi=use_roi,
            full_frame_fallback=full_frame_fallback,
        )
