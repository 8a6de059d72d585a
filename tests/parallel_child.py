"""Helpers for the parallel tests: environments that fail in workers, and a script to interrupt.

Run as a script: ``python parallel_child.py UPDATE SAVE_PATH`` trains until interrupted by SIGINT,
then saves the model and prints ``SAVED``.
"""

import multiprocessing
import os
import signal
import sys
import threading
import warnings

import gymnasium as gym
import numpy as np


class FailInWorker(gym.Wrapper):
    """Raises after ``after`` steps, but only inside a learner process (not in the main one)."""

    def __init__(self, env, after=300):
        super().__init__(env)
        self.after = after
        self.steps = 0

    def step(self, action):
        self.steps += 1
        if self.steps > self.after and multiprocessing.current_process().name.startswith("noisy-a3c"):
            raise RuntimeError("simulated failure inside the environment")
        return self.env.step(action)


def make_failing_env():
    return FailInWorker(gym.make("CartPole-v1"))


def _in_learner() -> bool:
    return multiprocessing.current_process().name.startswith("noisy-a3c")


def _rebuild(how):
    """Unpickle a :class:`BreaksOnArrival` env: fine in the main process, fatal in a learner."""
    if _in_learner():
        if how == "kill":
            os.kill(os.getpid(), signal.SIGKILL)  # as the kernel's OOM killer would
        raise RuntimeError("simulated failure while unpickling the environment")
    return BreaksOnArrival(gym.make("CartPole-v1"), how)


class BreaksOnArrival(gym.Wrapper):
    """An env that a learner cannot unpickle: it raises (``how="raise"``) or dies by SIGKILL (``"kill"``)."""

    def __init__(self, env, how):
        super().__init__(env)
        self.how = how

    def __reduce__(self):
        return _rebuild, (self.how,)


class Unpicklable(gym.Wrapper):
    def __init__(self, env):
        super().__init__(env)
        self.lock = threading.Lock()


class FixedLength(gym.Env):
    """Every episode lasts exactly ``length`` steps, whatever the actions."""

    def __init__(self, length=10):
        self.length = length
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        obs = np.array([self.t / self.length, float(action)], np.float32)
        return obs, float(action), self.t >= self.length, False, {}


if __name__ == "__main__":
    # a Ctrl-C must reach this script whatever the process that started it ignored or blocked (a signal's
    # SIG_IGN and the blocked-signal mask are inherited across exec): start as a fresh shell's command would
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    warnings.filterwarnings("ignore")
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_noisy_a3c import NoisyA3C

    class Announce(BaseCallback):
        def _on_step(self):
            if self.n_calls == 50:
                print("TRAINING", flush=True)
            return True

    update, path = sys.argv[1], sys.argv[2]
    model = NoisyA3C(
        "NoisyMlpPolicy",
        make_vec_env("CartPole-v1", n_envs=4, seed=0),
        n_workers=2,
        update=update,
        n_steps=8,
        seed=0,
        policy_kwargs=dict(net_arch=[32]),
    )
    try:
        model.learn(10**8, callback=Announce())
    except KeyboardInterrupt:
        model.save(path)
        print("SAVED", model.num_timesteps, flush=True)
