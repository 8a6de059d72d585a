"""The cup tracker of the handover episodes: the camera pipeline's detections turned into the servo's object.

Each pass of the camera pipeline (:meth:`CupTracker.perceive`) gives the cup's centre and axis (Eq. 1-3). A
detection further than ``jump_gate`` from the current estimate is not taken for the cup (after a hand-back: from
where it was last seen, within a radius that grows at ``regain_gate_speed``). A missing estimate is kept while the
gripper is within ``keep_estimate_radius`` of it (the fingers hide the cup at the grasp), and then the next pass
looks in the window where the cup was last seen (``window_while_hidden``); otherwise it is dropped and the arm holds.
A pass reaches the tracker ``perception_latency`` after its frame, and is lost with probability
``perception_dropout`` (``EpisodeConfig``).
With ``orient_to_cup`` the gripper orients to the running estimate of the cup's axis: it approaches perpendicular to
it, on the perpendicular nearest world +x (:func:`~robot_envs.control.grasp.grasp_frame`, Eq. 4), and the servo's
axes turn with it. The servo's object is the tracking point D of Eq. 5, ``grasp_depth`` past the cup's centre along
that approach.
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from robot_envs.control.grasp import approach_direction, grasp_frame, servo_frame
from robot_envs.control.handover import HandoverController
from robot_envs.perception.detector import NotFound
from robot_envs.perception.geometry import FloatArray, ToolOffset, rot_y, tracking_point
from robot_envs.perception.pipeline import CupPose
from robot_envs.scene import rotation_vector

if TYPE_CHECKING:
    from robot_envs.episode import EpisodeConfig
    from robot_envs.scene import CupHandoverScene


class CupTracker:
    """
    The episode's estimate of the cup, its axis, the grasp orientation and the servo's axes (see the module).

    :param config: The episode's settings (perception gates, the grasp, the servo's approach axis)
    :param controller: The handover controller, whose servo axes turn with the grasp (``set_frame``)
    """

    def __init__(self, config: EpisodeConfig, controller: HandoverController) -> None:
        self.config = config
        self.controller = controller
        self.n_perceived = 0

    def reset(self, rest_rotation: FloatArray) -> None:
        """
        Forget the cup: start an episode.

        :param rest_rotation: The arm's rest orientation (grip-site axes in the world)
        """
        self.side = rot_y(-math.pi / 2) @ rest_rotation  # approach (grip-site Z) along world +x
        self.ori = self.side.copy()
        forward = np.zeros(3)
        forward[self.config.servo.approach_axis] = 1.0
        self.forward = forward  # the side grasp's approach: world +x
        # the servo frame turns about the middle of the cup's region: about the world's origin, a metre away, turning
        # it would move a still cup's servo coordinates by centimetres per degree, and the servo would pause for the "move"
        hand = self.config.scene.hand
        self.frame_origin = 0.5 * (
            np.asarray(hand.region_low, dtype=np.float64) + np.asarray(hand.region_high, dtype=np.float64)
        )
        # the fixed side grasp's frame for Eq. 5: Z exactly along the approach
        self.fixed_grasp = grasp_frame(forward, np.array([0.0, 0.0, 1.0]), self.side[:, 0])
        self.estimate: FloatArray | None = None
        self.regain_from: tuple[FloatArray, float] | None = None  # after a hand-back: where and when last seen
        self.centre_estimate: FloatArray | None = None  # the cup's centre behind the tracking point
        self.rotation_estimate: FloatArray | None = None
        self.axis: FloatArray | None = None  # running estimate of the cup's axis (world, pointing up)
        self.servo_frame = np.eye(3)
        self.found = False
        self.hidden = False  # the last pass missed the cup and kept its estimate (the gripper hides it)
        self.n_perceived = 0
        self._in_flight: deque[tuple[float, CupPose | NotFound]] = deque()  # passes not yet arrived (latency)

    def _arrived(self, t: float, scene: CupHandoverScene, pose: CupPose | NotFound) -> CupPose | NotFound | None:
        # the pass rendered now reaches the tracker perception_latency later, or is lost (perception_dropout)
        cfg = self.config
        if cfg.perception_dropout > 0.0 and scene.noise_rng.random() < cfg.perception_dropout:
            pose = NotFound("the pass was lost (perception_dropout)")
        if cfg.perception_latency <= 0.0:
            return pose
        self._in_flight.append((t, pose))
        ready = None
        while self._in_flight and self._in_flight[0][0] <= t - cfg.perception_latency + 1e-9:
            ready = self._in_flight.popleft()[1]
        return ready

    def forget(self, t: float) -> None:
        """The cup leaves with the operator (a hand-back): look for it afresh, near where it was last seen at ``t``."""
        if self.estimate is not None:
            self.regain_from = (self.estimate.copy(), t)
        self.estimate = None
        self.found = False
        self.hidden = False

    def perceive(self, t: float, scene: CupHandoverScene) -> None:
        """
        One pass of the camera pipeline: the estimate kept, taken or dropped (see :class:`CupTracker`).

        :param t: The episode's time (s)
        :param scene: The scene whose camera looks
        """
        cfg = self.config
        renderer = scene.rgbd_renderer
        window = renderer.roi
        # while the gripper hides the cup, look for it in the window where it was last seen
        hidden = self.hidden and cfg.window_while_hidden
        pose = self._arrived(t, scene, scene.perceive(full_frame_fallback=not hidden))
        self.n_perceived += 1
        if pose is None:  # nothing has arrived yet: the estimate stays as it is
            return
        grip = scene.eef_position
        detected = pose if isinstance(pose, CupPose) and bool(np.all(np.isfinite(pose.position))) else None
        centre = None if detected is None else np.asarray(detected.position, dtype=np.float64)
        # validation gate: the cup moves a few cm/s; a detection that jumps further is something else (a dark
        # part of the robot next to a cup the fingers hide). After a hand-back, around where it was last seen
        reference, gate = self.estimate, cfg.jump_gate
        if reference is None and self.regain_from is not None and cfg.regain_gate_speed is not None:
            reference, since = self.regain_from
            gate = cfg.jump_gate + cfg.regain_gate_speed * (t - since)
        if centre is not None and reference is not None:
            jump = float(np.linalg.norm(self._tracking_point(centre) - reference))
            if not jump <= gate:
                detected = centre = None
        if detected is None:
            near = self.estimate is not None and float(np.linalg.norm(self.estimate - grip)) <= cfg.keep_estimate_radius
            if not near:  # too far to be the gripper hiding it: hold still (the controller's "not found")
                self.estimate = None
                self.found = False
                self.hidden = False
            else:
                self.hidden = True
                if window is not None and cfg.window_while_hidden:
                    renderer.roi = window
            return
        assert centre is not None
        self.rotation_estimate = np.asarray(detected.rotation, dtype=np.float64)
        if cfg.orient_to_cup:
            self._update_grasp(self.rotation_estimate[:, 1])
        self.centre_estimate = centre
        self.estimate = self._tracking_point(centre)
        self.regain_from = None
        self.found = True
        self.hidden = False

    def _update_grasp(self, axis: FloatArray) -> None:
        # the running axis estimate (pointing up, so that the axis' sign does not flip the average), the grasp
        # orientation perpendicular to it (Eq. 4: the gripper frame takes the grasp frame), the servo's axes with it
        cfg = self.config
        up = axis / np.linalg.norm(axis) * (1.0 if axis[2] >= 0.0 else -1.0)
        if self.axis is None:
            self.axis = up
        else:
            mixed = (1.0 - cfg.axis_gain) * self.axis + cfg.axis_gain * up
            self.axis = mixed / np.linalg.norm(mixed)
        approach = approach_direction(self.axis, self.forward, cfg.max_approach_tilt_deg)
        self.ori = grasp_frame(approach, self.axis, self.side[:, 0])
        self.servo_frame = servo_frame(self.ori, cfg.servo.approach_axis)
        self.controller.set_frame(self.servo_frame, self.frame_origin)

    def _tracking_point(self, centre: FloatArray) -> FloatArray:
        # Eq. 5 with the grip site as the gripper frame: D lies grasp_depth past the cup's centre along the approach
        tool = ToolOffset(flange_to_gripper=0.0, gripper_to_object=-self.config.grasp_depth)
        return tracking_point(centre, self.ori if self.config.orient_to_cup else self.fixed_grasp, tool)[0]

    def turn_level(self, max_angle: float) -> None:
        """Turn the commanded orientation toward the level side grasp by at most ``max_angle`` (rad)."""
        # turn the commanded orientation toward the level side grasp by at most max_angle (rad)
        rel = rotation_vector(self.side @ self.ori.T)
        angle = float(np.linalg.norm(rel))
        if angle <= max_angle:
            self.ori = self.side.copy()
        else:
            step = Rotation.from_rotvec(rel * (max_angle / angle)).as_matrix()
            self.ori = np.asarray(step, dtype=np.float64) @ self.ori

    def upright_rotation(self) -> FloatArray:
        """The smallest rotation that turns the estimated cup axis onto world +z."""
        # the smallest rotation that turns the estimated cup axis (object Y; the running estimate if the gripper
        # oriented to it, which is the turn the carry makes) onto world +z
        if self.axis is not None:
            axis = self.axis
        elif self.rotation_estimate is None:
            return np.eye(3)
        else:
            axis = self.rotation_estimate[:, 1] / np.linalg.norm(self.rotation_estimate[:, 1])
        up = np.array([0.0, 0.0, 1.0])
        cross = np.cross(axis, up)
        s, c = float(np.linalg.norm(cross)), float(axis @ up)
        if s < 1e-9:
            return np.eye(3)
        return np.asarray(Rotation.from_rotvec(cross / s * math.atan2(s, c)).as_matrix(), dtype=np.float64)


__all__ = ["CupTracker"]
