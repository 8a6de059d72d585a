"""The cup handover as a Gymnasium environment, ``robot_envs/CupHandover-v0``: the agent picks the servo's direction
per axis, the stepped servo picks the step, the handover state machine does the rest.

Paper: Sec. III-A (A3C makes the robot's servo decisions; Eq. 6-8 and Table I set the step) and Sec. IV.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from robot_envs.control.handover import Phase
from robot_envs.episode import EpisodeConfig, HandoverEpisode, Outcome, check_behaviour
from robot_envs.settings import v0_episode, v1_episode, v2_episode
from robot_envs.validation import check_field_types, check_finite, check_positive, config_from

#: The phases in the order of the observation's one-hot block (the layout agents were trained on)
PHASES: tuple[Phase, ...] = tuple(p for p in Phase if p is not Phase.HAND_BACK)
#: Phases observed in another's slot: handing the cup back ends in TRACK, the handover starting over
OBSERVED_AS: dict[Phase, Phase] = {Phase.HAND_BACK: Phase.TRACK}
#: Phases in which the agent's flags drive the servo; in the others the state machine acts alone
AGENT_PHASES: tuple[Phase, ...] = (Phase.TRACK, Phase.APPROACH, Phase.SEEK_CONTACT)
#: Observation layout: name -> (start, stop)
OBS_LAYOUT: dict[str, tuple[int, int]] = {
    "found": (0, 1),
    "error": (1, 4),
    "error_fine": (4, 7),
    "gripper": (7, 10),
    "force": (10, 13),
    "phase": (13, 13 + len(PHASES)),
}
OBS_DIM = OBS_LAYOUT["phase"][1]


@dataclass(frozen=True)
class RewardConfig:
    """
    Reward terms of :class:`CupHandoverEnv`, per step. The progress term is a training signal from ground truth
    (the cup's true grasp point: its centre + ``grasp_depth``), never observed.

    :param progress: Per axis and step, at most: ``progress * tanh(g / progress_scale)``, where g is how much the
        tick's servo displacement shortens the true error on that axis (negative when it lengthens it). It rates
        the tick's own command (the set-point move), not the arm's lagging response, so that each flag gets its
        own credit; the tanh keeps the creep of Area1 (0.25-0.5 mm per tick) about as informative as the 7 mm
        steps of Area5. Counted while the agent's flags act
    :param progress_scale: The displacement (m) at which the progress term reaches tanh(1) of its maximum
    :param time: Per step (a cost: negative)
    :param grip: Once, when the gripper closes on the cup (GRIP)
    :param success: Once, at a successful end (the handover done, or the cup placed)
    :param hand_contact: Once, when the robot touches the operator's hand (ends the episode)
    :param drop: Once, when the cup falls (ends the episode)
    :param safety_stop: Once, when the wrist force passes the safety limit (ends the episode)
    :param failure_pays_time: A failure that ends the episode (hand contact, drop, safety stop) also pays ``time``
        for every step left until the time limit, so that ending the episode early never costs less than waiting
        it out. Off by default here: the v0 agents were trained without it
    """

    progress: float = 0.05
    progress_scale: float = 0.0005
    time: float = -0.01
    grip: float = 2.0
    success: float = 10.0
    hand_contact: float = -10.0
    drop: float = -10.0
    safety_stop: float = -10.0
    failure_pays_time: bool = False

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("progress", "time", "grip", "success", "hand_contact", "drop", "safety_stop"):
            check_finite(f"RewardConfig.{name}", getattr(self, name))
        check_positive("RewardConfig.progress_scale", self.progress_scale, "distance in metres")


@dataclass(frozen=True)
class CupHandoverEnvConfig:
    """
    :param episode: The handover episode (scene, servo, state machine, operator and its behaviour, perception
        rate). Default: one move of the hand, perception every 4 control ticks, a 60 s limit, success once the
        operator has let go and the robot holds the cup (the carry that follows has no decision in it)
    :param reward: The reward terms
    :param force_scale: Forces are observed divided by this (N)
    :param error_clip: Position errors are clipped to +- this (m) before they are scaled
    :param error_scale: Position errors are observed divided by this (m): an MLP sees 10 cm as 1
    :param fine_scale: The fine copy of the error is ``tanh(e / fine_scale)``: the sign and size of the last
        centimetre, where the 5 mm alignment gate is decided, on a scale an MLP resolves
    """

    episode: EpisodeConfig = field(default_factory=v0_episode)
    reward: RewardConfig = field(default_factory=RewardConfig)
    force_scale: float = 10.0
    error_clip: float = 1.0
    error_scale: float = 0.1
    fine_scale: float = 0.01

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("force_scale", "error_clip", "error_scale", "fine_scale"):
            check_positive(name, getattr(self, name))


class OutcomeRewards(Protocol):
    """The reward terms both tasks share: the time cost, the grip and the episode's outcomes."""

    @property
    def time(self) -> float: ...

    @property
    def grip(self) -> float: ...

    @property
    def success(self) -> float: ...

    @property
    def hand_contact(self) -> float: ...

    @property
    def drop(self) -> float: ...

    @property
    def safety_stop(self) -> float: ...

    @property
    def failure_pays_time(self) -> bool: ...


class HandoverEnvBase(gym.Env[np.ndarray, np.ndarray]):
    """
    What the handover envs share: the episode, its reset (seed, operator behaviour), the info dict, rendering.

    :param render_mode: ``"rgb_array"`` renders the scene camera's colour image
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.episode: HandoverEpisode | None = None

    def _episode_config(self) -> EpisodeConfig:
        """The episode the env runs."""
        raise NotImplementedError

    def _obs(self) -> np.ndarray:
        raise NotImplementedError

    def _on_reset(self) -> None:
        """After the episode's reset, before the first observation."""

    def _finish(
        self, reward: float, before: Phase, rc: OutcomeRewards
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """
        The end of a step, the same in both tasks: the grip's and the outcome's rewards, the episode's end, the
        observation and the info.

        :param reward: The step's reward so far
        :param before: The phase before the tick
        :param rc: The reward terms
        """
        assert self.episode is not None
        ep = self.episode
        if ep.phase is Phase.GRIP and before is not Phase.GRIP:
            reward += rc.grip
        terminal = {
            Outcome.SUCCESS: rc.success,
            Outcome.HAND_CONTACT: rc.hand_contact,
            Outcome.DROP: rc.drop,
            Outcome.SAFETY_STOP: rc.safety_stop,
        }
        reward += terminal.get(ep.outcome, 0.0)
        if rc.failure_pays_time and ep.outcome in (Outcome.HAND_CONTACT, Outcome.DROP, Outcome.SAFETY_STOP):
            reward += rc.time * max(ep.scene.horizon - ep.scene.timestep, 0)
        terminated = ep.outcome in terminal
        truncated = ep.outcome is Outcome.TIMEOUT
        return self._obs(), float(reward), terminated, truncated, self._info()

    def _info(self) -> dict[str, Any]:
        assert self.episode is not None
        ep = self.episode
        return {
            "phase": ep.phase.value,
            "outcome": ep.outcome.value,
            "time_to_grasp": ep.time_to_grasp,
            "peak_force": ep.peak_force,
            "t": ep.t,
            "operator": ep.behaviour,
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """
        Start an episode.

        :param seed: The episode's seed (hand path, cup pose, operator delays, sensor noise)
        :param options: ``{"operator": name}`` picks the operator's behaviour for this episode, one of
            :data:`~robot_envs.episode.OPERATOR_BEHAVIOURS`; without it, ``config.episode.operator.behaviour``
        """
        super().reset(seed=seed)
        options = dict(options or {})
        behaviour = options.pop("operator", None)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; accepted: 'operator'")
        if behaviour is not None:
            check_behaviour(behaviour)
        if self.episode is None:
            self.episode = HandoverEpisode(self._episode_config(), seed=seed)
        # without a seed, the next episode's seed comes from the env's own generator (seeded by the first reset)
        episode_seed = seed if seed is not None else int(self.np_random.integers(2**31 - 1))
        self.episode.reset(seed=episode_seed, behaviour=behaviour)
        self._on_reset()
        return self._obs(), self._info()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self.episode is None:
            return None
        return np.asarray(self.episode.scene.rgbd_renderer.render().rgb)

    def close(self) -> None:
        if self.episode is not None:
            self.episode.close()
            self.episode = None


class CupHandoverEnv(HandoverEnvBase):
    """
    Human-to-robot cup handover with the camera pipeline in the loop.

    - Action: ``MultiDiscrete([3, 3, 3])``: the servo's direction flag per world axis (x, y, z), 0 -> -1,
      1 -> 0, 2 -> +1 (Eq. 7); the stepped servo sets the step magnitude (Table I, Eq. 8). The servo's gate
      (``ServoConfig.gate_agent``) holds the approach axis (world x) until y and z are aligned and the cup has
      stayed still for 2 s. Flags act in TRACK, APPROACH and SEEK_CONTACT; from first contact on, the state
      machine grips, complies, waits for the let-go and carries on its own.
    - Observation (float32, ``OBS_LAYOUT``): ``found`` (1 if the pipeline has a cup estimate), ``error``
      (estimated grasp point minus the measured grip site, world, in units of ``error_scale``, 0 when not found),
      ``error_fine`` (``tanh(error / fine_scale)``), ``gripper`` (measured grip site, m), ``force`` (wrist force
      on the gripper minus the unloaded baseline, N / ``force_scale``), ``phase``
      (one-hot over :data:`PHASES`). Nothing comes from privileged simulator state.
    - Reward: :class:`RewardConfig`.
    - ``terminated``: success, hand contact, drop or safety stop; ``truncated``: the scene's time limit.
      ``info``: ``phase``, ``outcome``, ``time_to_grasp`` (s), ``peak_force`` (N), ``t`` (s), ``operator``.
    - ``reset(options={"operator": name})`` picks the operator's behaviour (:data:`~robot_envs.episode.OPERATOR_BEHAVIOURS`).

    :param config: Settings: ``None`` for the defaults, or a mapping of the config's fields (nested mappings for
        nested configs, as ``gym.make(..., config={"episode": {"perceive_every": 2}})`` or rl-zoo's ``--env-kwargs``
        write them); checked here, before any scene is built
    :param render_mode: ``"rgb_array"`` renders the scene camera's colour image
    """

    def __init__(self, config: CupHandoverEnvConfig | Mapping[str, Any] | None = None, render_mode: str | None = None) -> None:
        super().__init__(render_mode)
        self.config = config_from("config", config, CupHandoverEnvConfig)
        self.action_space = spaces.MultiDiscrete([3, 3, 3])
        clip, big = self.config.error_clip / self.config.error_scale, 100.0
        low = np.zeros(OBS_DIM, dtype=np.float32)
        high = np.ones(OBS_DIM, dtype=np.float32)
        for name, bound in (("error", clip), ("error_fine", 1.0), ("gripper", 3.0), ("force", big)):
            start, stop = OBS_LAYOUT[name]
            low[start:stop], high[start:stop] = -bound, bound
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

    def _episode_config(self) -> EpisodeConfig:
        return self.config.episode

    def _true_error(self) -> np.ndarray:
        # ground truth: the cup's grasp point minus the grip site (a training signal only)
        assert self.episode is not None
        scene = self.episode.scene
        approach = np.zeros(3)
        approach[self.episode.config.servo.approach_axis] = 1.0
        return np.asarray(scene.cup_position + self.episode.config.grasp_depth * approach - scene.eef_position)

    def _obs(self) -> np.ndarray:
        assert self.episode is not None
        ep = self.episode
        cfg = self.config
        lay = OBS_LAYOUT
        obs = np.zeros(OBS_DIM, dtype=np.float32)
        grip = ep.scene.eef_position
        est = ep.estimate
        if est is not None:
            error = np.clip(est - grip, -cfg.error_clip, cfg.error_clip)
            obs[lay["found"][0]] = 1.0
            obs[slice(*lay["error"])] = error / cfg.error_scale
            obs[slice(*lay["error_fine"])] = np.tanh(error / cfg.fine_scale)
        obs[slice(*lay["gripper"])] = np.clip(grip, -3.0, 3.0)
        force = ep.ticks[-1].force if ep.ticks else np.full(3, np.nan)
        if np.all(np.isfinite(force)):
            obs[slice(*lay["force"])] = np.clip(force / cfg.force_scale, -100.0, 100.0)
        obs[lay["phase"][0] + PHASES.index(OBSERVED_AS.get(ep.phase, ep.phase))] = 1.0
        return obs

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.episode is None:
            raise RuntimeError("call reset() before step()")
        ep = self.episode
        rc = self.config.reward
        flags = np.asarray(action, dtype=np.int64).reshape(3) - 1
        before = ep.phase
        acting = before in AGENT_PHASES
        if acting:
            error, setpoint = self._true_error(), ep.setpoint
        ep.tick(flags if acting else None)
        reward = rc.time
        if acting:
            delta = ep.setpoint - setpoint  # the servo's displacement this tick (Eq. 7)
            gain = np.abs(error) - np.abs(error - delta)
            reward += rc.progress * float(np.tanh(gain / rc.progress_scale).sum())
        return self._finish(reward, before, rc)


# --- robot_envs/CupHandover-v1: the agent sets the gripper's velocity -------------------------------------------

#: Observation layout of CupHandover-v1: name -> (start, stop). Vectors are in the servo's axes (the approach
#: first), which turn with the perceived cup, so that one policy serves every tilt
VELOCITY_OBS_LAYOUT: dict[str, tuple[int, int]] = {
    "found": (0, 1),
    "error": (1, 4),
    "error_fine": (4, 7),
    "cup_axis": (7, 10),
    "velocity": (10, 13),
    "force": (13, 16),
    "gripper": (16, 19),
    "phase": (19, 19 + len(PHASES)),
}
VELOCITY_OBS_DIM = VELOCITY_OBS_LAYOUT["phase"][1]


@dataclass(frozen=True)
class VelocityRewardConfig:
    """
    Reward terms of :class:`CupHandoverVelocityEnv`, per step. The progress term is a training signal from ground
    truth (the cup's true grasp point: its centre + ``grasp_depth`` along the approach), never observed.

    :param progress: At most per step: ``progress * g / d_max``, where g is how much the step's commanded displacement
        d shortens the true distance to the grasp point (``|e| - |e - d|``, negative when it lengthens it) and
        d_max the largest displacement a step can command. Counted while the agent acts (before contact)
    :param time: Per step (a cost: negative): what makes a faster handover worth more
    :param grip: Once, when the gripper closes on the cup (GRIP)
    :param success: Once, at a successful end (the operator has let go and the robot holds the cup)
    :param hand_contact: Once, when the robot touches the operator's hand (ends the episode)
    :param drop: Once, when the cup falls (ends the episode)
    :param safety_stop: Once, when the wrist force passes the safety limit (ends the episode)
    :param failure_pays_time: A failure that ends the episode (hand contact, drop, safety stop) also pays ``time``
        for every step left until the time limit. Without it a 60 s episode's time cost (-11.6) is more than a hand
        contact's -10, and an agent learns to end its episodes on the operator's hand
    """

    progress: float = 0.05
    time: float = -0.01
    grip: float = 5.0
    success: float = 10.0
    hand_contact: float = -10.0
    drop: float = -10.0
    safety_stop: float = -10.0
    failure_pays_time: bool = True

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("progress", "time", "grip", "success", "hand_contact", "drop", "safety_stop"):
            check_finite(f"VelocityRewardConfig.{name}", getattr(self, name))


@dataclass(frozen=True)
class CupHandoverVelocityEnvConfig:
    """
    :param episode: The handover episode. Default: the gripper oriented to the perceived cup, tilts over the scene's
        +-35 degrees, one move of the hand, perception every 2 control ticks, a 60 s limit, success once the
        operator has let go and the robot holds the cup
    :param reward: The reward terms
    :param max_speed: The speed (m/s) an action of 1 commands on an axis: the stepped servo's top speed (Area5 of
        Table I) by default, so the agent is never faster than the servo far from the cup, only less cautious near it
    :param force_scale: Forces are observed divided by this (N)
    :param error_clip: Position errors are clipped to +- this (m) before they are scaled
    :param error_scale: Position errors are observed divided by this (m)
    :param fine_scale: The fine copy of the error is ``tanh(e / fine_scale)``
    """

    episode: EpisodeConfig = field(default_factory=v1_episode)
    reward: VelocityRewardConfig = field(default_factory=VelocityRewardConfig)
    max_speed: float = 0.15
    force_scale: float = 10.0
    error_clip: float = 1.0
    error_scale: float = 0.1
    fine_scale: float = 0.01

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("max_speed", "force_scale", "error_clip", "error_scale", "fine_scale"):
            check_positive(name, getattr(self, name))


class CupHandoverVelocityEnv(HandoverEnvBase):
    """
    Human-to-robot cup handover with continuous control: ``robot_envs/CupHandover-v1``.

    - Action: ``Box(-1, 1, (3,))``: the gripper's velocity per servo axis (:attr:`HandoverEpisode.servo_frame`:
      x is the approach, perpendicular to the perceived cup's axis), in units of ``max_speed``; values outside
      [-1, 1] are clipped. It acts in TRACK, APPROACH and SEEK_CONTACT, with no gate: the agent decides when to
      approach, within the robot's own limits (:class:`~robot_envs.control.VelocityConfig`, ``HandoverConfig.velocity``:
      ``separation_gain``, ``contact_speed``, ``setpoint_lead``, and the approach funnel ``funnel_slope``: near the
      cup only from the approach side). From a contact at the cup on, the state machine
      (grip at 3 N in the grasp zone, impedance control, the let-go test, the carry) acts alone, as with the
      scripted servo.
    - Observation (float32, :data:`VELOCITY_OBS_LAYOUT`), from perception and proprioception only: ``found``,
      ``error`` (the pipeline's grasp point minus the measured grip site, servo axes, / ``error_scale``, 0 when not
      found), ``error_fine`` (``tanh(error / fine_scale)``), ``cup_axis`` (the perceived axis, servo axes),
      ``velocity`` (the set-point's last move / ``max_speed``: the action after the robot's speed limits, see
      ``HandoverConfig.velocity.separation_gain`` and ``contact_speed``), ``force`` (wrist force minus the unloaded
      baseline, servo axes, / ``force_scale``), ``gripper`` (grip site, world, m) and ``phase`` (one-hot over
      :data:`PHASES`).
    - Reward: :class:`VelocityRewardConfig`, term by term.
    - ``terminated``: success, hand contact, drop or safety stop; ``truncated``: the scene's time limit.
      ``info``: as ``CupHandover-v0``'s.
    - ``reset(options={"operator": name})`` picks the operator's behaviour (:data:`~robot_envs.episode.OPERATOR_BEHAVIOURS`).

    :param config: Settings: ``None`` for the defaults, or a mapping of the config's fields (nested mappings for
        nested configs, as ``gym.make(..., config={"episode": {"perceive_every": 2}})`` or rl-zoo's ``--env-kwargs``
        write them); checked here, before any scene is built
    :param render_mode: ``"rgb_array"`` renders the scene camera's colour image
    """

    def __init__(
        self, config: CupHandoverVelocityEnvConfig | Mapping[str, Any] | None = None, render_mode: str | None = None
    ) -> None:
        super().__init__(render_mode)
        self.config = config_from("config", config, CupHandoverVelocityEnvConfig)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        clip, big = self.config.error_clip / self.config.error_scale, 100.0
        low = np.zeros(VELOCITY_OBS_DIM, dtype=np.float32)
        high = np.ones(VELOCITY_OBS_DIM, dtype=np.float32)
        bounds = {"error": clip, "error_fine": 1.0, "cup_axis": 1.0, "velocity": 1.0, "force": big, "gripper": 3.0}
        for name, bound in bounds.items():
            start, stop = VELOCITY_OBS_LAYOUT[name]
            low[start:stop], high[start:stop] = -bound, bound
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._velocity = np.zeros(3)

    def _episode_config(self) -> EpisodeConfig:
        return self.config.episode

    def _on_reset(self) -> None:
        self._velocity = np.zeros(3)

    @property
    def max_displacement(self) -> float:
        """The largest set-point move per axis and tick (m): ``max_speed`` times the control period."""
        return self.config.max_speed * self.config.episode.servo.dt

    def _true_error(self) -> np.ndarray:
        # ground truth: the cup's grasp point (centre + grasp_depth along the approach) minus the grip site
        assert self.episode is not None
        ep = self.episode
        approach = ep.controller.approach_direction
        return np.asarray(ep.scene.cup_position + ep.config.grasp_depth * approach - ep.scene.eef_position)

    def _obs(self) -> np.ndarray:
        assert self.episode is not None
        ep, cfg, lay = self.episode, self.config, VELOCITY_OBS_LAYOUT
        frame = ep.servo_frame  # columns: the servo's axes in the world
        obs = np.zeros(VELOCITY_OBS_DIM, dtype=np.float32)
        grip = ep.scene.eef_position
        est = ep.estimate
        if est is not None:
            error = np.clip(frame.T @ (est - grip), -cfg.error_clip, cfg.error_clip)
            obs[lay["found"][0]] = 1.0
            obs[slice(*lay["error"])] = error / cfg.error_scale
            obs[slice(*lay["error_fine"])] = np.tanh(error / cfg.fine_scale)
        axis = ep.cup_axis_estimate
        if axis is not None:
            obs[slice(*lay["cup_axis"])] = frame.T @ axis
        obs[slice(*lay["velocity"])] = self._velocity
        force = ep.ticks[-1].force if ep.ticks else np.full(3, np.nan)
        if np.all(np.isfinite(force)):
            obs[slice(*lay["force"])] = np.clip(frame.T @ force / cfg.force_scale, -100.0, 100.0)
        obs[slice(*lay["gripper"])] = np.clip(grip, -3.0, 3.0)
        obs[lay["phase"][0] + PHASES.index(OBSERVED_AS.get(ep.phase, ep.phase))] = 1.0
        return obs

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.episode is None:
            raise RuntimeError("call reset() before step()")
        ep, rc = self.episode, self.config.reward
        command = np.asarray(action, dtype=np.float64).reshape(-1)
        if command.shape != (3,) or not np.all(np.isfinite(command)):
            raise ValueError(f"the action must be 3 finite velocities in [-1, 1] (servo axes), got {action!r}")
        command = np.clip(command, -1.0, 1.0)
        before = ep.phase
        acting = before in AGENT_PHASES
        reward = rc.time
        if acting:
            error, setpoint = self._true_error(), ep.setpoint
            ep.tick(displacement=command * self.max_displacement)
            delta = ep.setpoint - setpoint  # the set-point's move this tick (the agent's, or zero once in contact)
            gain = float(np.linalg.norm(error) - np.linalg.norm(error - delta))
            reward += rc.progress * gain / self.max_displacement
            # what the set-point did: the agent's command after the robot's speed limits (separation, contact)
            self._velocity = np.clip(ep.servo_frame.T @ delta / self.max_displacement, -1.0, 1.0)
        else:
            ep.tick()
            self._velocity = np.zeros(3)
        return self._finish(reward, before, rc)


#: The observation of ``CupHandover-v2``: v1's (:data:`VELOCITY_OBS_LAYOUT`) and what a moving cup needs
V2_OBS_LAYOUT: dict[str, tuple[int, int]] = {
    **VELOCITY_OBS_LAYOUT,
    "cup_velocity": (VELOCITY_OBS_DIM, VELOCITY_OBS_DIM + 3),
    "estimate_age": (VELOCITY_OBS_DIM + 3, VELOCITY_OBS_DIM + 4),
}
V2_OBS_DIM = V2_OBS_LAYOUT["estimate_age"][1]


@dataclass(frozen=True)
class CupHandoverV2EnvConfig(CupHandoverVelocityEnvConfig):
    """
    :class:`CupHandoverVelocityEnvConfig` with ``CupHandover-v2``'s episode (:func:`~robot_envs.settings.v2_episode`:
    a person's moving hand, cups at any tilt within +-60 degrees and any yaw, estimates 0.1 s late and lost on 5 % of
    the passes).

    :param velocity_gain: Weight of a new estimate's velocity in the observed running velocity of the cup (0-1)
    :param max_age: The estimate's age is observed as ``min(age, max_age) / max_age`` (s)
    """

    episode: EpisodeConfig = field(default_factory=v2_episode)
    velocity_gain: float = 0.5
    max_age: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("max_age", self.max_age, "seconds")
        if not (0.0 < self.velocity_gain <= 1.0):
            raise ValueError(f"velocity_gain must be in (0, 1], got {self.velocity_gain!r}")


class CupHandoverV2Env(CupHandoverVelocityEnv):
    """
    Human-to-robot handover of a cup the person keeps moving: ``robot_envs/CupHandover-v2``.

    As ``CupHandover-v1`` (:class:`CupHandoverVelocityEnv`: the gripper's velocity per servo axis, the same reward
    and ends), on :func:`~robot_envs.settings.v2_episode`. The observation (:data:`V2_OBS_LAYOUT`) adds what the
    pipeline's estimates say of the cup's motion: ``cup_velocity`` (the running velocity of the estimate, from the
    passes that arrived, servo axes, / ``max_speed``, clipped to +-1) and ``estimate_age`` (the time since the last
    detection arrived, / ``max_age``, at most 1). The agent sees only what perception estimates, with its latency
    and its lost passes, and the wrist force; the cup's true pose enters only the progress reward.

    :param config: Settings: ``None`` for the defaults, or a mapping of :class:`CupHandoverV2EnvConfig`'s fields
    :param render_mode: ``"rgb_array"`` renders the scene camera's colour image
    """

    def __init__(
        self, config: CupHandoverV2EnvConfig | Mapping[str, Any] | None = None, render_mode: str | None = None
    ) -> None:
        super().__init__(config_from("config", config, CupHandoverV2EnvConfig), render_mode)
        v1 = self.observation_space
        assert isinstance(v1, spaces.Box)
        low = np.concatenate([v1.low, -np.ones(3, np.float32), np.zeros(1, np.float32)])
        high = np.concatenate([v1.high, np.ones(4, np.float32)])
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._seen: tuple[np.ndarray, float] | None = None
        self._cup_velocity = np.zeros(3)

    def _on_reset(self) -> None:
        super()._on_reset()
        self._seen = None
        self._cup_velocity = np.zeros(3)

    def _obs(self) -> np.ndarray:
        assert self.episode is not None
        ep, cfg = self.episode, self.config
        assert isinstance(cfg, CupHandoverV2EnvConfig)
        est = ep.estimate
        if est is not None and (self._seen is None or not np.array_equal(est, self._seen[0])):
            if self._seen is not None and ep.t > self._seen[1]:  # a new estimate has arrived: the cup's velocity
                velocity = (est - self._seen[0]) / (ep.t - self._seen[1])
                self._cup_velocity += cfg.velocity_gain * (velocity - self._cup_velocity)
            self._seen = (est.copy(), ep.t)
        obs = np.zeros(V2_OBS_DIM, dtype=np.float32)
        obs[:VELOCITY_OBS_DIM] = super()._obs()
        obs[slice(*V2_OBS_LAYOUT["cup_velocity"])] = np.clip(ep.servo_frame.T @ self._cup_velocity / cfg.max_speed, -1, 1)
        age = cfg.max_age if self._seen is None else min(ep.t - self._seen[1], cfg.max_age)
        obs[V2_OBS_LAYOUT["estimate_age"][0]] = age / cfg.max_age
        return obs
