"""The parallel learners: averaged gradients over torch.distributed and asynchronous Hogwild A3C."""

import multiprocessing
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import torch.distributed as dist
import torch.multiprocessing as mp
from parallel_child import BreaksOnArrival, FixedLength, Unpicklable, make_failing_env
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv
from torch import nn

from sb3_noisy_a3c import NoisyA3C
from sb3_noisy_a3c.parallel import WorkerError
from sb3_noisy_a3c.parallel.averaged import AveragedContext
from sb3_noisy_a3c.parallel.payload import weights_checksum
from sb3_noisy_a3c.parallel.processes import free_port, learner_context, threads_per_worker

pytestmark = pytest.mark.timeout(180)
HERE = Path(__file__).resolve().parent
TINY = dict(net_arch=[16])


def _model(update, n_workers=2, **kwargs):
    env = make_vec_env("CartPole-v1", n_envs=4, seed=0)
    return NoisyA3C("NoisyMlpPolicy", env, n_workers=n_workers, update=update, n_steps=8, seed=0, policy_kwargs=TINY, **kwargs)


class RecordingA3C(NoisyA3C):
    """A subclass with its own loss: every call leaves the learner's pid in $RECORD_DIR (and scales the loss)."""

    def _compute_loss(self, data):
        loss, terms = super()._compute_loss(data)
        with open(Path(os.environ["RECORD_DIR"]) / f"{os.getpid()}.{type(self).__name__}", "a") as file:
            file.write("x")
        return 0.5 * loss, terms


def _recorded(directory):
    return {int(path.stem): path.suffix[1:] for path in Path(directory).iterdir()}


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is not running
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split(")")[-1].split()[0] != "Z"


def _grad_worker(rank, world, port, out_dir):
    dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=world)
    th.manual_seed(0)
    net = nn.Sequential(nn.Linear(3, 4), nn.Tanh(), nn.Linear(4, 2))  # the same weights on every rank
    x = th.randn(5, 3, generator=th.Generator().manual_seed(100 + rank))  # different data
    net(x).pow(2).sum().backward()
    own = [p.grad.clone() for p in net.parameters()]
    stopped = AveragedContext(rank, world).reduce_gradients(list(net.parameters())).stopped
    th.save({"own": own, "avg": [p.grad.clone() for p in net.parameters()], "stopped": stopped}, f"{out_dir}/{rank}.pt")
    dist.destroy_process_group()


def test_averaged_gradient_is_the_mean_of_the_workers_gradients(tmp_path):
    world = 3
    mp.spawn(_grad_worker, args=(world, free_port(), str(tmp_path)), nprocs=world, join=True)
    results = [th.load(tmp_path / f"{rank}.pt") for rank in range(world)]
    for i in range(len(results[0]["own"])):
        expected = th.stack([r["own"][i] for r in results]).mean(0)
        for r in results:
            assert not r["stopped"]
            assert th.allclose(r["avg"][i], expected, atol=1e-6)
            assert th.equal(r["avg"][i], results[0]["avg"][i])  # bitwise the same on every rank


@pytest.mark.parametrize(("worker_envs", "updates"), [("split", 32), ("copy", 16)])
def test_averaged_replicas_stay_bitwise_identical(worker_envs, updates):
    model = _model("averaged", worker_envs=worker_envs)
    # split: 1024 / (4 envs x 8 steps) = 32 averaged updates (one learner's count); copy: 1024 / (2 x 4 x 8) = 16
    model.learn(1024)
    assert model.num_timesteps == 1024
    assert model._n_updates == updates
    assert len(model.replica_checksums) == 2
    assert len(set(model.replica_checksums)) == 1
    assert model.replica_checksums[0] == weights_checksum(model.policy)


@pytest.mark.parametrize("worker_envs", ["split", "copy"])
@pytest.mark.parametrize("update", ["averaged", "async"])
def test_total_timesteps_is_global_and_callbacks_fire(update, worker_envs, tmp_path):
    class Counter(BaseCallback):
        def __init__(self):
            super().__init__()
            self.events = {"start": 0, "step": 0, "rollout_end": 0, "end": 0}

        def _on_training_start(self):
            self.events["start"] += 1

        def _on_step(self):
            self.events["step"] += 1
            return True

        def _on_rollout_end(self):
            self.events["rollout_end"] += 1

        def _on_training_end(self):
            self.events["end"] += 1

    counter = Counter()
    checkpoints = CheckpointCallback(save_freq=40, save_path=str(tmp_path / "ckpt"), name_prefix="m")
    evaluation = EvalCallback(
        make_vec_env("CartPole-v1", n_envs=1, seed=5),
        eval_freq=60,
        n_eval_episodes=2,
        log_path=str(tmp_path / "eval"),
        verbose=0,
    )
    model = _model(update, tensorboard_log=str(tmp_path / "tb"), worker_envs=worker_envs)
    model.learn(2048, callback=[counter, checkpoints, evaluation], progress_bar=True, log_interval=4)
    assert 2048 <= model.num_timesteps < 2048 + 2 * 4 * 8 + 2 * 4
    assert counter.events["start"] == counter.events["end"] == 1
    # one per step of every learner: K x (its envs) global steps, 4 (split: 2 envs each) or 8 (copy: 4 each)
    per_step = 4 if worker_envs == "split" else 8
    assert 2048 // per_step - 2 <= counter.events["step"] <= 2048 // per_step + 10
    assert model.n_envs == 4 and model.rollout_buffer.n_envs == 4  # the model's own envs, after a split too
    assert counter.events["rollout_end"] > 0
    assert list((tmp_path / "ckpt").glob("m_*_steps.zip"))
    assert len(evaluation.evaluations_timesteps) >= 2
    assert list((tmp_path / "tb").glob("NoisyA3C_*/events.out.tfevents*"))
    assert not multiprocessing.active_children()


@pytest.mark.parametrize("update", ["averaged", "async"])
def test_save_with_two_workers_load_and_continue_with_any(update, tmp_path):
    model = _model(update)
    model.learn(512)
    model.save(tmp_path / "k2")
    single = NoisyA3C.load(tmp_path / "k2", env=make_vec_env("CartPole-v1", n_envs=4, seed=1), n_workers=1)
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, single.policy.state_dict()[key]), key
    single.learn(128)
    other = "async" if update == "averaged" else "averaged"
    again = NoisyA3C.load(tmp_path / "k2", env=make_vec_env("CartPole-v1", n_envs=4, seed=2), n_workers=2, update=other)
    again.learn(256, reset_num_timesteps=False)
    assert again.num_timesteps >= 512 + 256


@pytest.mark.parametrize("update", ["averaged", "async"])
def test_sigkill_of_a_worker_raises_in_time_without_orphans(update):
    class Killer(BaseCallback):
        victim = None
        killed_at = None

        def _on_step(self):
            if self.killed_at is None and self.num_timesteps >= 400:
                children = multiprocessing.active_children()
                self.victim = children[0]
                os.kill(self.victim.pid, signal.SIGKILL)
                self.killed_at = time.monotonic()
            return True

    killer = Killer()
    model = _model(update)
    with pytest.raises(WorkerError, match=r"worker \d \(pid \d+\) was killed by SIGKILL"):
        model.learn(10**7, callback=killer)
    assert time.monotonic() - killer.killed_at < 30
    assert not multiprocessing.active_children()
    assert not _alive(killer.victim.pid)


@pytest.mark.parametrize("update", ["averaged", "async"])
def test_a_worker_that_raises_is_named_with_its_error(update):
    env = DummyVecEnv([make_failing_env] * 2)
    model = NoisyA3C("NoisyMlpPolicy", env, n_workers=2, update=update, n_steps=8, seed=0, policy_kwargs=TINY)
    start = time.monotonic()
    with pytest.raises(WorkerError, match=r"worker \d \(pid \d+\) raised: RuntimeError: simulated failure"):
        model.learn(10**7)
    assert time.monotonic() - start < 60
    assert not multiprocessing.active_children()


@pytest.mark.parametrize("update", ["averaged", "async"])
def test_every_learner_runs_the_callers_subclass(update, tmp_path, monkeypatch):
    monkeypatch.setenv("RECORD_DIR", str(tmp_path))  # the spawned learners inherit it
    env = make_vec_env("CartPole-v1", n_envs=4, seed=0)
    model = RecordingA3C("NoisyMlpPolicy", env, n_workers=2, update=update, n_steps=8, seed=0, policy_kwargs=TINY)

    class UntilBothRecorded(BaseCallback):  # a Hogwild worker may finish a short run before the other starts
        def _on_step(self):
            return len(list(tmp_path.iterdir())) < 2 or self.num_timesteps < 512

    model.learn(10**6, callback=UntilBothRecorded())
    assert model.num_timesteps < 10**6
    learners = _recorded(tmp_path)
    assert set(learners.values()) == {"RecordingA3C"}
    assert len(learners) == 2  # rank 0 and rank 1, or the two Hogwild workers
    assert (os.getpid() in learners) == (update == "averaged")  # the async main process does not learn
    if update == "averaged":
        assert len(set(model.replica_checksums)) == 1


def test_a_subclass_defined_in_main_runs_in_every_learner(tmp_path):
    script = tmp_path / "main_subclass.py"
    script.write_text(
        "import os, sys, warnings\nwarnings.filterwarnings('ignore')\n"
        "from stable_baselines3.common.env_util import make_vec_env\n"
        "from sb3_noisy_a3c import NoisyA3C\n"
        "class MainA3C(NoisyA3C):\n"
        "    def _compute_loss(self, data):\n"
        "        open(os.path.join(sys.argv[1], f'{os.getpid()}.MainA3C'), 'a').close()\n"
        "        return super()._compute_loss(data)\n"
        "if __name__ == '__main__':\n"
        "    env = make_vec_env('CartPole-v1', n_envs=2, seed=0)\n"
        "    m = MainA3C('NoisyMlpPolicy', env, n_workers=2, n_steps=8, seed=0, policy_kwargs=dict(net_arch=[16]))\n"
        "    m.learn(256)\n"
        "    print(os.getpid(), len(set(m.replica_checksums)))\n"
    )
    records = tmp_path / "records"
    records.mkdir()
    result = subprocess.run([sys.executable, str(script), str(records)], capture_output=True, text=True, timeout=150)
    assert result.returncode == 0, result.stderr[-2000:]
    pid, distinct = map(int, result.stdout.split())
    learners = _recorded(records)
    assert len(learners) == 2 and pid in learners and set(learners.values()) == {"MainA3C"}
    assert distinct == 1


def test_a_script_that_trains_outside_its_main_guard_is_told_before_any_learner_starts(tmp_path):
    script = tmp_path / "unguarded.py"
    script.write_text(
        "import warnings\nwarnings.filterwarnings('ignore')\n"
        "from sb3_noisy_a3c import NoisyA3C\n"
        "model = NoisyA3C('NoisyMlpPolicy', 'CartPole-v1', n_workers=2, n_steps=8, policy_kwargs=dict(net_arch=[16]))\n"
        "if __name__ == '__main__':\n"
        "    pass  # a guard elsewhere in the script does not count\n"
        "model.learn(256)\n"
    )
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    assert "RuntimeError: n_workers > 1 starts learner processes" in result.stderr
    assert 'outside `if __name__ == "__main__":`' in result.stderr and str(script) in result.stderr
    assert "exited with status" not in result.stderr  # said before a learner starts, not after it dies


@pytest.mark.parametrize("update", ["averaged", "async"])
@pytest.mark.parametrize(
    ("how", "message"),
    [
        ("raise", r"worker \d \(pid \d+\) raised: RuntimeError: simulated failure while unpickling"),
        ("kill", r"worker \d \(pid \d+\) was killed by SIGKILL"),
    ],
)
def test_a_worker_that_dies_while_unpickling_its_env_is_named_in_time(update, how, message):
    env = DummyVecEnv([lambda: BreaksOnArrival(gym.make("CartPole-v1"), how)] * 2)
    model = NoisyA3C("NoisyMlpPolicy", env, n_workers=2, update=update, n_steps=8, seed=0, policy_kwargs=TINY)
    start = time.monotonic()
    with pytest.raises(WorkerError, match=message):
        model.learn(10**7)
    assert time.monotonic() - start < 30
    assert not multiprocessing.active_children()


@pytest.mark.parametrize("update", ["averaged", "async"])
def test_the_start_up_payload_goes_through_a_private_file_that_is_removed(update, tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where mkstemp writes it
    seen = []

    class Look(BaseCallback):
        def _on_step(self):
            seen.extend(tmp_path.glob("noisy-a3c-*.payload"))
            return True

    model = _model(update)
    model.learn(256, callback=Look())
    if update == "async":  # kept until the workers stop (averaged: removed once all are ready)
        assert seen and all(path.stat().st_mode & 0o077 == 0 for path in set(seen) if path.exists())
    assert not list(tmp_path.glob("noisy-a3c-*.payload"))


def _run_dying_learners(tmp_path, update, prologue, net_arch):
    """Run a script whose learners die as ``prologue`` (run when spawn imports it in a learner) says;
    assert that ``learn()`` names the SIGKILL within 30 s and leaves no process behind."""
    script = tmp_path / "dies_at_start.py"
    script.write_text(
        "import os, signal, sys, time, warnings\nwarnings.filterwarnings('ignore')\n"
        "import sb3_noisy_a3c.parallel.averaged as averaged\n"
        f"if __name__ == '__mp_main__':\n{prologue}"
        "from stable_baselines3.common.env_util import make_vec_env\n"
        "from sb3_noisy_a3c import NoisyA3C\n"
        "from sb3_noisy_a3c.parallel import WorkerError\n"
        "if __name__ == '__main__':\n"
        "    env = make_vec_env('CartPole-v1', n_envs=2, seed=0)\n"
        f"    kw = dict(net_arch={net_arch!r})\n"
        "    m = NoisyA3C('NoisyMlpPolicy', env, n_workers=2, update=sys.argv[1], seed=0, policy_kwargs=kw)\n"
        "    start = time.monotonic()\n"
        "    try:\n"
        "        m.learn(10**7)\n"
        "    except WorkerError as exc:\n"
        "        print(f'{time.monotonic() - start:.1f}', exc, flush=True)\n"
    )
    child = subprocess.Popen([sys.executable, str(script), update], stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, _ = child.communicate(timeout=90)
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
    assert child.returncode == 0
    seconds, message = out.split(" ", 1)
    assert float(seconds) < 30
    assert re.search(r"worker \d \(pid \d+\) was killed by SIGKILL", message), message
    deadline = time.monotonic() + 5
    while _session_processes(child.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _session_processes(child.pid)


@pytest.mark.parametrize("update", ["averaged", "async"])
def test_a_worker_killed_before_it_reads_its_payload_is_named_in_time(update, tmp_path):
    """A learner that dies while spawn re-imports the main module, before it reads anything from its
    parent, with a payload larger than a pipe holds: the parent used to block for ever writing it."""
    prologue = "    os.kill(os.getpid(), signal.SIGKILL)  # a learner killed during start-up (e.g. out of memory)\n"
    _run_dying_learners(tmp_path, update, prologue, net_arch=[256, 256])  # about 2 MB: more than a pipe's 64 KiB


def test_a_learner_killed_while_the_group_forms_is_named_in_time(tmp_path):
    """A learner that dies after it said it is ready, while rank 0 joins the process group: rank 0's
    join used to wait for the 120 s collective timeout."""
    prologue = (
        "    def die(*args, **kwargs):\n"
        "        time.sleep(1.0)  # rank 0 is in its join by now\n"
        "        os.kill(os.getpid(), signal.SIGKILL)\n"
        "    averaged._join_group = die\n"
    )
    _run_dying_learners(tmp_path, "averaged", prologue, net_arch=[16])


def _session_processes(sid):
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().split(")")[-1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":
            pids.append(int(stat.parent.name))
    return pids


@pytest.mark.parametrize("update", ["averaged", "async"])
def test_ctrl_c_stops_every_worker_and_keeps_a_savable_model(update, tmp_path):
    path = tmp_path / "interrupted"
    child = subprocess.Popen(
        [sys.executable, str(HERE / "parallel_child.py"), update, str(path)],
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        assert child.stdout.readline().strip() == "TRAINING"
        assert len(_session_processes(child.pid)) >= 3  # main + 2 learners
        os.killpg(child.pid, signal.SIGINT)  # what Ctrl-C sends: the whole foreground group
        start = time.monotonic()
        out, _ = child.communicate(timeout=30)
        assert time.monotonic() - start < 10
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
    assert child.returncode == 0
    assert out.startswith("SAVED")
    deadline = time.monotonic() + 5
    while _session_processes(child.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _session_processes(child.pid)
    model = NoisyA3C.load(path)
    assert all(th.isfinite(p).all() for p in model.policy.parameters())


class _StopAt(BaseCallback):
    def __init__(self, steps):
        super().__init__()
        self.steps = steps

    def _on_step(self):
        return self.num_timesteps < self.steps


@pytest.mark.parametrize("worker_envs", ["split", "copy"])
def test_a_callback_that_stops_the_last_rollout_on_its_last_step_does_not_hang_the_peers(worker_envs):
    model = _model("averaged", worker_envs=worker_envs)
    per_update = model.n_steps * model.n_envs * (1 if worker_envs == "split" else 2)
    start = time.monotonic()
    model.learn(4 * per_update, callback=_StopAt(4 * per_update))  # stops at the step that reaches the total
    assert time.monotonic() - start < 60  # the peers waited in their update until the collectives' timeout before
    assert model.num_timesteps == 4 * per_update and len(set(model.replica_checksums)) == 1


def test_async_with_two_workers_learns_cartpole_v0():
    from stable_baselines3.common.callbacks import StopTrainingOnRewardThreshold

    from sb3_noisy_a3c.experiments import build_model

    model, _ = build_model("CartPole-v0", "improved-indep", seed=0, overrides=dict(n_workers=2, update="async"))
    stop = StopTrainingOnRewardThreshold(reward_threshold=195)
    evaluation = EvalCallback(
        make_vec_env("CartPole-v0", n_envs=1, seed=1234), callback_on_new_best=stop, eval_freq=250, n_eval_episodes=10
    )
    model.learn(400_000, callback=evaluation)  # 48k to 150k in 8 runs here; Hogwild timing varies
    assert evaluation.best_mean_reward >= 195


def test_torchrun_smoke(tmp_path):
    out = tmp_path / "model"
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc-per-node",
        "2",
        "-m",
        "sb3_noisy_a3c",
        "train",
        "--env",
        "CartPole-v0",
        "--timesteps",
        "2048",
        "--seed",
        "3",
        "--output",
        str(out),
        "--eval-episodes",
        "2",
        "--no-progress-bar",
        "--hyperparams",
        "n_envs=2",
    ]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=150, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.count("saved ") == 1  # rank 0 saves and reports
    assert "evaluation on CartPole-v0" in result.stdout
    model = NoisyA3C.load(out)
    assert model.n_workers == 2 and model.num_timesteps >= 2048


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(n_workers=0), "n_workers must be an integer >= 1"),
        (dict(n_workers=2, update="sync"), "accepted values: averaged, async"),
        (dict(n_workers=2, worker_threads=0), "worker_threads must be an integer >= 1"),
    ],
)
def test_bad_parallel_settings(kwargs, message):
    with pytest.raises(ValueError, match=message):
        NoisyA3C("NoisyMlpPolicy", "CartPole-v1", **kwargs)


def test_unpicklable_env_is_refused_before_any_process_starts():
    env = DummyVecEnv([lambda: Unpicklable(gym.make("CartPole-v1"))])
    with pytest.raises(ValueError, match="cannot be pickled to a worker process"):
        NoisyA3C("NoisyMlpPolicy", env, n_workers=2)
    model = NoisyA3C("NoisyMlpPolicy", env, n_workers=1)
    model.n_workers = 2
    with pytest.raises(ValueError, match="cannot be pickled"):
        model.learn(100)
    assert not multiprocessing.active_children()


def test_thread_split():
    cores = len(os.sched_getaffinity(0))
    assert threads_per_worker(1) == cores
    assert threads_per_worker(2) == max(1, cores // 2)
    assert threads_per_worker(64) == 1
    assert threads_per_worker(2, requested=3) == 3


@pytest.mark.parametrize("update", ["averaged", "async"])
def test_episodes_are_stamped_with_the_global_step_at_which_they_finished(update):
    from sb3_noisy_a3c.common.callbacks import EpisodeRecorder

    length, n_envs, n_steps = 10, 2, 8
    recorder = EpisodeRecorder()
    env = make_vec_env(FixedLength, n_envs=n_envs, seed=0, env_kwargs=dict(length=length))
    model = NoisyA3C("NoisyMlpPolicy", env, n_workers=2, update=update, n_steps=n_steps, seed=0, policy_kwargs=TINY)
    model.learn(4000, callback=recorder)
    stamps = np.array([step for step, *_ in recorder.episodes])
    k = np.arange(1, len(stamps) + 1)
    assert len(stamps) > 200 and (np.diff(stamps) >= 0).all()
    # The k-th episode ends once the learners have taken k * length steps of finished episodes (a lower
    # bound), and before k + 2 * n_envs episodes (one in progress in each of the 2 x n_envs envs) have
    # finished; a stamp is the first callback step at or after it (2 x n_envs global steps each). In
    # averaged mode the other learner's episodes reach the callbacks with its next gradient, a rollout late.
    late = 2 * n_envs + (2 * n_envs * n_steps if update == "averaged" else 0)
    assert (stamps >= k * length).all(), f"{int((stamps < k * length).sum())} episodes stamped before they ended"
    assert (stamps <= (k + 2 * n_envs) * length + late).all(), f"stamped up to {(stamps - k * length).max()} late"
    assert stamps[-1] <= model.num_timesteps


def test_hogwild_workers_update_shared_weights_without_a_lock():
    model = _model("async")
    before = {k: v.clone() for k, v in model.policy.named_parameters()}
    model.learn(512)
    assert any(not th.equal(before[k], v) for k, v in model.policy.named_parameters())
    assert all(p.is_shared() for p in model.policy.parameters())
    states = model.policy.optimizer.state
    assert all(state["square_avg"].is_shared() for state in states.values())  # RMSprop statistics, shared
    assert min(float(state["step"]) for state in states.values()) >= 512 // (4 * 8) - 2
    assert np.isfinite(model.logger.name_to_value.get("train/value_loss", 0.0))


def test_workers_do_not_outlive_the_main_process(tmp_path):
    script = tmp_path / "orphan.py"
    script.write_text(
        "import sys, warnings\nwarnings.filterwarnings('ignore')\n"
        "from stable_baselines3.common.callbacks import BaseCallback\n"
        "from stable_baselines3.common.env_util import make_vec_env\n"
        "from sb3_noisy_a3c import NoisyA3C\n"
        "class Die(BaseCallback):\n"
        "    def _on_step(self):\n"
        "        if self.n_calls == 50:\n"
        "            import os, signal; os.kill(os.getpid(), signal.SIGKILL)\n"
        "        return True\n"
        "if __name__ == '__main__':\n"
        "    m = NoisyA3C('NoisyMlpPolicy', make_vec_env('CartPole-v1', n_envs=2), n_workers=2, update=sys.argv[1])\n"
        "    m.learn(10**7, callback=Die())\n"
    )
    for update in ("averaged", "async"):
        child = subprocess.Popen([sys.executable, str(script), update], start_new_session=True)
        child.wait(timeout=120)
        assert child.returncode == -signal.SIGKILL
        deadline = time.monotonic() + 10
        while _session_processes(child.pid) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not _session_processes(child.pid), f"{update}: workers outlived the main process"


@pytest.mark.skipif("forkserver" not in multiprocessing.get_all_start_methods(), reason="no fork server here")
def test_learners_fork_from_a_server_started_with_the_model_and_use_several_threads():
    from multiprocessing import forkserver

    model = _model("averaged", worker_threads=2)
    assert learner_context().get_start_method() == "forkserver"
    assert forkserver._forkserver._forkserver_pid is not None  # started by the constructor, importing meanwhile
    assert "torch" in forkserver._forkserver._preload_modules
    # a learner forked from a process that has run OpenMP threads hangs in its first parallel region:
    # the server never runs a torch op, so two threads per learner train
    start = time.monotonic()
    model.learn(4 * 8 * 2 * 4)
    assert time.monotonic() - start < 60 and len(set(model.replica_checksums)) == 1


def test_learn_runs_in_threads_other_than_main():
    """The SIGINT deferral is a no-op off the main thread; training there still works."""
    model = NoisyA3C("NoisyMlpPolicy", "CartPole-v1", n_steps=8, policy_kwargs=TINY)
    errors = []
    thread = threading.Thread(target=lambda: errors.append(None) if model.learn(64) else None)
    thread.start()
    thread.join(60)
    assert errors == [None]


def test_hogwild_shares_adam_statistics_too():
    model = _model("async", use_rms_prop=False)
    model.learn(512)
    states = list(model.policy.optimizer.state.values())
    assert states and all(s["exp_avg"].is_shared() and s["exp_avg_sq"].is_shared() for s in states)
    assert min(float(s["step"]) for s in states) >= 512 // (4 * 8) - 2  # both workers advanced the shared count


@pytest.mark.parametrize("update", ["async", "averaged"])
def test_optimizers_from_outside_torch_train_in_parallel(update):
    # the Atari and MinAtar blocks' optimizer; a worker's loaded optimizer carries torch's own flags in `defaults`
    from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike

    env = make_vec_env("CartPole-v1", n_envs=4, seed=0)
    kwargs = {**TINY, "optimizer_class": RMSpropTFLike, "optimizer_kwargs": dict(eps=1e-5)}
    model = NoisyA3C("NoisyMlpPolicy", env, n_workers=2, update=update, n_steps=8, seed=0, policy_kwargs=kwargs)
    model.learn(512)
    assert model.num_timesteps >= 512
    assert isinstance(model.policy.optimizer, RMSpropTFLike)


def test_cli_trains_with_two_workers(tmp_path, capsys):
    from sb3_noisy_a3c.cli import main

    out = tmp_path / "m"
    assert (
        main(
            [
                "train",
                "--env",
                "CartPole-v1",
                "--timesteps",
                "512",
                "--n-workers",
                "2",
                "--update",
                "async",
                "--output",
                str(out),
                "--eval-episodes",
                "1",
                "--no-progress-bar",
                "--n-envs",
                "2",
            ]
        )
        == 0
    )
    assert NoisyA3C.load(out).n_workers == 2
    assert main(["train", "--env", "CartPole-v1", "--update", "hogwild", "--n-workers", "2"]) == 2
    assert "accepted values: averaged, async" in capsys.readouterr().err
