"""Callbacks used by the CLI and the benchmarks."""

from __future__ import annotations

import re
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor, ResultsWriter

from sb3_noisy_a3c.common.envs import monitor_t_start
from sb3_noisy_a3c.common.validation import check_int


class EpisodeRecorder(BaseCallback):
    """
    Record every finished training episode (from Monitor's ``info["episode"]``) and, optionally,
    stop when the mean of the last ``window`` episodes reaches ``threshold``.

    The "reward boundary" of the paper's Fig. 7(c): CartPole-v0 counts as solved when the mean
    of the last 100 episodes is at least 195.

    :param threshold: Reward boundary whose first crossing by the windowed mean is recorded
    :param window: Number of episodes in the mean
    :param stop: Stop training at the crossing (otherwise only record it)
    :param verbose: Verbosity level
    """

    def __init__(self, threshold: float | None = None, window: int = 100, stop: bool = True, verbose: int = 0) -> None:
        super().__init__(verbose)
        check_int("window", window)
        self.threshold = threshold
        self.stop = stop
        self.window = window
        self.recent: deque[float] = deque(maxlen=window)
        #: (env steps, wall-clock seconds, episode return, episode length) for every episode
        self.episodes: list[tuple[int, float, float, int]] = []
        #: Env steps at which the windowed mean first reached the threshold (None if never)
        self.solved_at: int | None = None
        self.solved_time: float | None = None
        # the clock starts here, just before learn(): start-up of parallel learners counts too
        self._start = time.perf_counter()

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            episode = info.get("episode")
            if episode is None:
                continue
            self.recent.append(float(episode["r"]))
            self.episodes.append(
                (self.num_timesteps, time.perf_counter() - self._start, float(episode["r"]), int(episode["l"]))
            )
            if (
                self.threshold is not None
                and self.solved_at is None
                and len(self.recent) == self.window
                and float(np.mean(self.recent)) >= self.threshold
            ):
                self.solved_at = self.num_timesteps
                self.solved_time = time.perf_counter() - self._start
                if self.verbose:
                    print(f"Mean of the last {self.window} episodes >= {self.threshold} at {self.num_timesteps} steps")
                if self.stop:
                    return False
        return True


def latest_checkpoint(folder: str | Path, name_prefix: str = "rl_model") -> Path | None:
    """
    The newest model saved by SB3's ``CheckpointCallback`` in ``folder`` (``{name_prefix}_{steps}_steps.zip``,
    the most steps), to continue a run from; None when there is none.

    :param folder: The callback's ``save_path``
    :param name_prefix: The callback's ``name_prefix``
    """
    pattern = re.compile(rf"{re.escape(name_prefix)}_(\d+)_steps\.zip")
    found = [(int(m.group(1)), p) for p in Path(folder).glob(f"{name_prefix}_*_steps.zip") if (m := pattern.fullmatch(p.name))]
    return max(found)[1] if found else None


def truncate_monitor(path: str | Path, steps: int) -> int:
    """
    Drop the rows of a :class:`MonitorWriter` CSV whose games ended after ``steps`` env steps (its
    ``env_steps`` column), keeping the header: what a run resumed from the checkpoint at ``steps`` replays.

    :param path: The CSV
    :param steps: Env steps of the checkpoint
    :return: The number of rows dropped
    """
    path = Path(path)
    lines = path.read_text().splitlines(keepends=True)
    if len(lines) < 2:
        return 0
    comment, columns, rows = lines[0], lines[1], lines[2:]
    index = columns.strip().split(",").index("env_steps")
    kept = [row for row in rows if row.strip() and int(float(row.strip().split(",")[index])) <= steps]
    path.write_text(comment + columns + "".join(kept))
    return len(rows) - len(kept)


class MonitorWriter(BaseCallback):
    """
    Write every finished training episode (``info["episode"]``) to a CSV in SB3's Monitor format, with the
    global env steps at its end in an ``env_steps`` column, so that SB3's ``results_plotter.load_results``
    and ``rl_zoo3.plots`` read the run.

    For vectorised envs that report Monitor's episodes themselves and cannot be wrapped by ``Monitor``:
    :class:`~sb3_noisy_a3c.common.atari.AtariVecEnv` reports each whole game's true (unclipped) score,
    where SB3's ``VecMonitor`` would sum the clipped rewards of each life.

    :param filename: The CSV (SB3 adds ``.monitor.csv`` unless the name ends with ``monitor.csv``)
    :param override_existing: Start the file anew (True) or append to it (False: a resumed run; the rows keep
        the file's clock, as ``load_results`` orders them by time)
    :param resume_at: With ``override_existing=False``, the env steps of the checkpoint the run resumes from: the
        rows of games that ended after it are dropped, since the resumed run plays those steps again
    :param clock: A function giving the run's own clock in seconds (for example its training wall-clock summed
        over the segments of a resumed run), written at each game's end to a ``train_s`` column; None: no column
    :param verbose: Verbosity level
    """

    def __init__(
        self,
        filename: str | Path,
        override_existing: bool = True,
        resume_at: int | None = None,
        clock: Callable[[], float] | None = None,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        self.filename = str(filename)
        self.override_existing = override_existing
        self.resume_at = resume_at
        self.clock = clock
        self.writer: ResultsWriter | None = None
        self.t_start = time.time()

    def _init_callback(self) -> None:
        path = self.filename if self.filename.endswith(Monitor.EXT) else f"{self.filename}.{Monitor.EXT}"
        previous = None if self.override_existing else monitor_t_start(path)
        if previous is not None and self.resume_at is not None:
            truncate_monitor(path, self.resume_at)
        self.t_start = time.time() if previous is None else previous
        header: dict[str, float | str] = {"t_start": self.t_start, "env_id": "see the run's summary"}
        extra = ("env_steps", "train_s") if self.clock is not None else ("env_steps",)
        self.writer = ResultsWriter(path, header=header, extra_keys=extra, override_existing=previous is None)

    def _on_step(self) -> bool:
        assert self.writer is not None, "the writer opens when training starts"
        for info in self.locals.get("infos", []):
            episode = info.get("episode")
            if episode is not None:
                row = {"r": float(episode["r"]), "l": int(episode["l"]), "t": round(time.time() - self.t_start, 6)}
                if self.clock is not None:
                    row["train_s"] = round(self.clock(), 3)
                self.writer.write_row({**row, "env_steps": self.num_timesteps})
        return True

    def _on_training_end(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
