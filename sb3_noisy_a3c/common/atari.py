"""
A Stable-Baselines3 ``VecEnv`` over ale-py's C++ vector environment.

SB3's Atari pipeline (``make_atari_env`` + ``VecFrameStack``) steps each game in Python, one after the
other; ``ale_py.vector_env.AtariVectorEnv`` steps them in C++ threads and does the preprocessing there
(no-op starts, frame skip with max-pooling, 84x84 grayscale, frame stacking). This adapter gives it the
semantics of SB3's ``AtariWrapper`` + ``VecFrameStack(4)`` + ``Monitor``: a life loss ends the training
episode (the game goes on), FIRE starts each life, rewards are clipped to their sign for training, and
``info["episode"]`` carries the whole game's unclipped score so that SB3's ``ep_rew_mean`` is the real one.
"""

from __future__ import annotations

import itertools
import os
import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from sb3_noisy_a3c.common.validation import check_int

#: ALE action index of FIRE in the minimal action sets that have it
FIRE = 1


def register_ale() -> bool:
    """
    Register ale-py's games with Gymnasium; False when ale-py is not installed.

    Re-exported by :mod:`sb3_noisy_a3c.common.envs`, which builds every kind of env on top of this module.
    """
    try:
        import ale_py  # optional dependency (the ``atari`` extra): imported only when a game is asked for
    except ImportError:
        return False
    gym.register_envs(ale_py)
    return True


def _ale_spec(env_id: str) -> gym.envs.registration.EnvSpec:
    """The Gymnasium spec of an ALE game, with a ValueError naming what is accepted otherwise."""
    accepted = "an ALE game id such as 'PongNoFrameskip-v4', 'BreakoutNoFrameskip-v4' or 'ALE/Breakout-v5'"
    if not register_ale():
        raise ValueError(f"{env_id!r} needs ale-py, which is not installed: pip install 'sb3-noisy-a3c[atari]'")
    try:
        spec = gym.spec(env_id)
    except gym.error.Error as error:
        raise ValueError(f"Unknown environment {env_id!r} ({error}); accepted: {accepted}") from None
    if "ale_py" not in str(spec.entry_point) or "game" not in spec.kwargs:
        raise ValueError(f"{env_id!r} is not an Atari game; accepted: {accepted}")
    return spec


def _group_envs(game: str, groups: list[slice], num_threads: int | None, frame_stack: int, **options: Any) -> list[Any]:
    """
    One ``ale_py.vector_env.AtariVectorEnv`` per group of games, with SB3's Atari preprocessing but for what
    :class:`AtariVecEnv` does itself: life losses (the C++ env's own ``episodic_life`` resets the whole game
    at each one) and reward clipping (the score must stay unclipped).

    :param game: ROM name
    :param groups: The games of each group, as slices of the env index
    :param num_threads: C++ threads per group (None: the CPU cores shared out between the groups)
    :param frame_stack: Frames stacked per observation
    :param options: The C++ env's other options (``frameskip``, ``noop_max``, ``use_fire_reset``, ...)
    """
    # ale-py is optional (the ``atari`` extra): imported when a game is built, not with the package
    from ale_py.vector_env import AtariVectorEnv

    n_envs = groups[-1].stop
    threads = num_threads or max(1, min(n_envs, (os.cpu_count() or 1) // len(groups)))
    return [
        AtariVectorEnv(
            game,
            group.stop - group.start,
            num_threads=min(threads, group.stop - group.start),
            autoreset_mode="SameStep",
            stack_num=frame_stack,
            episodic_life=False,
            life_loss_info=False,
            reward_clipping=False,
            **options,
        )
        for group in groups
    ]


class AtariVecEnv(VecEnv):
    """
    SB3 ``VecEnv`` over ``ale_py.vector_env.AtariVectorEnv`` with the semantics of SB3's Atari pipeline.

    Observations are ``uint8`` arrays of shape ``(n_envs, frame_stack, 84, 84)``, channel first, newest
    frame last, as SB3's CNN policies expect (no ``VecTransposeImage`` needed). With
    ``terminal_on_life_loss`` a life loss reports ``done`` (with ``terminal_observation``) while the
    game goes on, and the older frames of the stack read zero for the next steps, as after
    ``VecFrameStack``'s reset. ``info["episode"]`` (``r``, ``l``, ``t``, like SB3's ``Monitor``) is
    reported at game over only, with the sum of the raw rewards of the whole game and its length in
    emulator frames (agent steps x frameskip, as SB3's ``Monitor`` counts under ``AtariWrapper``). The time limit of the
    game (``max_num_frames_per_episode``) is a truncation (``TimeLimit.truncated``), so it is bootstrapped.

    SB3's ``FireResetEnv`` presses FIRE inside ``reset``; the C++ env does so at game start, and after a
    life loss this adapter replaces the next action of that game with FIRE (one agent step per life).

    The games can be split into ``n_groups`` C++ vector envs that step independently
    (:meth:`send_group` / :meth:`recv_group`), so that a learner computes the actions of one group while
    the other steps. Each game is seeded by its own index, so the grouping does not change the games.

    :param game: ROM name (snake case, e.g. ``"breakout"``)
    :param n_envs: Number of games stepped in parallel
    :param frame_stack: Frames stacked per observation
    :param frameskip: Emulator frames per agent step (max-pooled over the last two)
    :param noop_max: Up to this many no-op actions at each game start
    :param terminal_on_life_loss: End the training episode at each life loss
    :param clip_reward: Report ``sign(reward)`` (the score in ``info["episode"]`` stays unclipped)
    :param fire_reset: Press FIRE at the start of each life in games that have it
    :param repeat_action_probability: Sticky actions (0 for the v4 ids, 0.25 for v5)
    :param full_action_space: Use the 18 actions instead of the game's minimal set
    :param max_num_frames_per_episode: Emulator frames after which a game is truncated
    :param num_threads: C++ threads per group (default: the CPU cores shared out between the groups)
    :param n_groups: Independent C++ vector envs the games are split into (1 or 2; 2 needs ``n_envs >= 2``)
    """

    def __init__(
        self,
        game: str,
        n_envs: int,
        frame_stack: int = 4,
        frameskip: int = 4,
        noop_max: int = 30,
        terminal_on_life_loss: bool = True,
        clip_reward: bool = True,
        fire_reset: bool = True,
        repeat_action_probability: float = 0.0,
        full_action_space: bool = False,
        max_num_frames_per_episode: int = 108_000,
        num_threads: int | None = None,
        n_groups: int = 1,
    ) -> None:
        # ale-py is optional (the ``atari`` extra): imported when a game is built, not with the package
        from ale_py import Action

        check_int("n_envs", n_envs)
        check_int("frame_stack", frame_stack)
        check_int("frameskip", frameskip)
        if n_groups not in (1, 2) or n_groups > n_envs:
            raise ValueError(f"n_groups must be 1 or 2 (and at most n_envs={n_envs}), got {n_groups}")
        self.game = game
        # the C++ envs cannot be pickled: a copy (e.g. for a parallel learner) is built from these
        self._init_kwargs: dict[str, Any] = {
            "game": game,
            "n_envs": n_envs,
            "frame_stack": frame_stack,
            "frameskip": frameskip,
            "noop_max": noop_max,
            "terminal_on_life_loss": terminal_on_life_loss,
            "clip_reward": clip_reward,
            "fire_reset": fire_reset,
            "repeat_action_probability": repeat_action_probability,
            "full_action_space": full_action_space,
            "max_num_frames_per_episode": max_num_frames_per_episode,
            "num_threads": num_threads,
            "n_groups": n_groups,
        }
        bounds = np.linspace(0, n_envs, n_groups + 1).round().astype(int)
        #: The games of each group, as slices of the env index
        self.groups: list[slice] = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        self._ales = _group_envs(
            game,
            self.groups,
            num_threads,
            frame_stack=frame_stack,
            frameskip=frameskip,
            noop_max=noop_max,
            use_fire_reset=fire_reset,
            repeat_action_probability=repeat_action_probability,
            full_action_space=full_action_space,
            max_num_frames_per_episode=max_num_frames_per_episode,
        )
        first = self._ales[0]
        self.render_mode: str | None = None  # read by VecEnv.__init__
        super().__init__(n_envs, first.single_observation_space, first.single_action_space)
        self.terminal_on_life_loss = terminal_on_life_loss
        self.clip_reward = clip_reward
        meanings = first.ale.get_action_set()
        self._has_fire = fire_reset and len(meanings) >= 3 and meanings[FIRE] == Action.FIRE
        self._frameskip = frameskip
        self._init_game_state(n_envs, frame_stack)

    def _init_game_state(self, n_envs: int, frame_stack: int) -> None:
        """
        What the adapter tracks for every game: lives, a FIRE due, the frames since the stack was cleared, the
        score and length of the game, and the clock.

        :param n_envs: Number of games
        :param frame_stack: Frames stacked per observation
        """
        self._lives = np.zeros(n_envs, dtype=np.int64)
        self._needs_fire = np.zeros(n_envs, dtype=bool)
        # agent steps since the stack was last cleared (at frame_stack - 1 and beyond: nothing to clear)
        self._since_clear = np.full(n_envs, frame_stack, dtype=np.int64)
        self._score = np.zeros(n_envs, dtype=np.float64)
        self._length = np.zeros(n_envs, dtype=np.int64)
        self._start = time.time()
        #: Seconds spent blocked waiting for the C++ threads (the env's share of a learner's time)
        self.wait_seconds = 0.0

    def reset(self) -> VecEnvObs:
        """Start every game anew, seeded by the last ``seed()`` call."""
        seeds = None if self._seeds[0] is None else np.asarray(self._seeds, dtype=np.int64)
        obs = np.empty((self.num_envs, *self.observation_space.shape), dtype=np.uint8)  # type: ignore[misc]
        for group, ale in zip(self.groups, self._ales, strict=True):
            obs[group], info = ale.reset(seed=None if seeds is None else seeds[group])
            self._lives[group] = info["lives"]
        self._reset_seeds()
        self._needs_fire[:] = False
        self._since_clear[:] = self.observation_space.shape[0]  # type: ignore[index]
        self._score[:] = 0.0
        self._length[:] = 0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Send the actions to the C++ threads (they step while the caller goes on)."""
        actions = np.asarray(actions).reshape(self.num_envs)
        for g, group in enumerate(self.groups):
            self.send_group(g, actions[group])

    def step_wait(self) -> VecEnvStepReturn:
        """Receive the step of every group, with SB3's done/terminal_observation/episode conventions."""
        results = [self.recv_group(g) for g in range(len(self.groups))]
        if len(results) == 1:
            return results[0]
        return (
            np.concatenate([r[0] for r in results]),
            np.concatenate([r[1] for r in results]),
            np.concatenate([r[2] for r in results]),
            [info for r in results for info in r[3]],
        )

    def send_group(self, g: int, actions: np.ndarray) -> None:
        """
        Send the actions of group ``g`` (its games step in C++ threads while the caller goes on).

        :param g: Group index
        :param actions: One action per game of the group
        """
        group = self.groups[g]
        actions = np.asarray(actions, dtype=np.int64).reshape(group.stop - group.start)
        fire = self._needs_fire[group]
        if fire.any():
            actions = np.where(fire, FIRE, actions)
            fire[:] = False
        self._ales[g].send(actions)

    def recv_group(self, g: int) -> VecEnvStepReturn:
        """
        Wait for the step of group ``g``; SB3's conventions, for the games of that group only.

        :param g: Group index
        """
        group = self.groups[g]
        start = time.perf_counter()
        obs, rewards, terminated, truncated, ale_info = self._ales[g].recv()
        self.wait_seconds += time.perf_counter() - start
        lives = ale_info["lives"].astype(np.int64)
        game_over = terminated | truncated
        score, length, since_clear = self._score[group], self._length[group], self._since_clear[group]  # views
        score += rewards
        length += self._frameskip  # Monitor under SB3's AtariWrapper counts emulator frames
        life_lost = (lives < self._lives[group]) & ~game_over
        self._lives[group] = lives
        if self._has_fire:
            self._needs_fire[group] |= life_lost
        dones = game_over | life_lost if self.terminal_on_life_loss else game_over.copy()
        stack = obs.shape[1]
        since_clear += 1
        # VecFrameStack zeroes the older frames at a reset; the game goes on in C++, so hide them here
        for i in np.flatnonzero(since_clear < stack - 1):
            obs[i, : stack - 1 - since_clear[i]] = 0
        infos: list[dict[str, Any]] = [{} for _ in range(len(dones))]
        if dones.any():
            final_obs = ale_info.get("final_obs")
            now = time.time()
            for i in np.flatnonzero(dones):
                info = infos[i]
                if game_over[i]:
                    info["terminal_observation"] = final_obs[i] if final_obs is not None else obs[i].copy()
                    info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                    info["episode"] = {"r": float(score[i]), "l": int(length[i]), "t": round(now - self._start, 6)}
                    score[i] = 0.0
                    length[i] = 0
                else:
                    # the game goes on: the new "episode" starts from a cleared stack, as VecFrameStack does
                    info["terminal_observation"] = obs[i].copy()
                    info["TimeLimit.truncated"] = False
                    obs[i, :-1] = 0
                    since_clear[i] = 0
                info["lives"] = int(lives[i])
        rewards = np.sign(rewards) if self.clip_reward else rewards
        return obs, rewards.astype(np.float32), dones, infos

    def __getstate__(self) -> dict[str, Any]:
        return {"init_kwargs": self._init_kwargs}

    def __setstate__(self, state: dict[str, Any]) -> None:
        # a fresh copy of the games (seed it, then reset), as SB3's parallel learners expect of an env
        self.__init__(**state["init_kwargs"])  # type: ignore[misc]

    def close(self) -> None:
        """Stop the C++ threads."""
        for ale in self._ales:
            ale.close()

    # The games live in C++: attribute access applies to this adapter itself, identically for every index.
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of the adapter, once per index."""
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the adapter."""
        setattr(self, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of the adapter, once per index."""
        return [getattr(self, method_name)(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """
        True for SB3's ``Monitor`` only: ``info["episode"]`` is Monitor's, so that ``evaluate_policy``
        counts whole games and their true scores (not the episodes that end at a life loss).
        """
        return [wrapper_class is Monitor for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Rendering is not supported by the C++ vector env."""
        return [None for _ in range(self.num_envs)]


def make_atari_vec_env(
    env_id: str,
    n_envs: int = 16,
    seed: int | None = None,
    frame_stack: int = 4,
    evaluation: bool = False,
    num_threads: int | None = None,
    n_groups: int | None = None,
    **kwargs: Any,
) -> AtariVecEnv:
    """
    A fast equivalent of SB3's ``VecFrameStack(make_atari_env(env_id, n_envs, seed), 4)``.

    The game, sticky-action probability, action space and time limit come from the id's registration:
    the v4 ``NoFrameskip`` ids get SB3's frame skip of 4, the ``ALE/...-v5`` ids keep their own
    (4, sticky actions 0.25).

    :param env_id: An ALE id (``PongNoFrameskip-v4``, ``BreakoutNoFrameskip-v4``, ``ALE/Pong-v5``, ...)
    :param n_envs: Number of games stepped in parallel
    :param seed: Seed of the first game (game i gets ``seed + i``); None for a random start
    :param frame_stack: Frames stacked per observation
    :param evaluation: Whole games and unclipped rewards (the true score), as for SB3 evaluation
    :param num_threads: C++ threads per group of games
    :param n_groups: Groups of games that step independently (default: 2 when ``n_envs >= 2``, which
        lets :class:`~sb3_noisy_a3c.NoisyA3C` act for one group while the other steps)
    :param kwargs: Further :class:`AtariVecEnv` arguments (e.g. ``noop_max``, ``terminal_on_life_loss``)
    """
    spec = _ale_spec(env_id)
    check_int("n_envs", n_envs)
    check_int("frame_stack", frame_stack)
    frameskip = spec.kwargs.get("frameskip", 4)
    if not isinstance(frameskip, int):
        raise ValueError(
            f"{env_id!r} skips a random number of frames {frameskip}; accepted: the NoFrameskip-v4 or ALE/...-v5 ids"
        )
    options: dict[str, Any] = {
        "frameskip": 4 if frameskip == 1 else frameskip,
        "repeat_action_probability": float(spec.kwargs.get("repeat_action_probability", 0.0)),
        "full_action_space": bool(spec.kwargs.get("full_action_space", False)),
        "max_num_frames_per_episode": int(spec.kwargs.get("max_num_frames_per_episode") or 108_000),
    }
    if evaluation:
        options.update(terminal_on_life_loss=False, clip_reward=False)
    options.update(kwargs)
    groups = n_groups if n_groups is not None else min(2, n_envs)
    env = AtariVecEnv(
        str(spec.kwargs["game"]), n_envs, frame_stack=frame_stack, num_threads=num_threads, n_groups=groups, **options
    )
    env.seed(seed)
    return env
