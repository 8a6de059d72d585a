"""sb3_noisy_a3c.parallel.pool: a killed sweep leaves no worker process behind, and a finished one ends."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

SWEEP = """
import os, sys, time
from pathlib import Path
from sb3_noisy_a3c.parallel.pool import worker_pool

def work(path):
    Path(path).write_text(str(os.getpid()))
    time.sleep(120)

if __name__ == "__main__":
    with worker_pool(1) as pool:
        pool.map(work, [sys.argv[1]])
"""


SWEEP_WITH_REPLACED_WORKERS = """
import time
from sb3_noisy_a3c.parallel.pool import worker_pool

def work(seconds):
    time.sleep(seconds)
    return seconds

if __name__ == "__main__":
    # the short task's replacement worker has started and waits for work when the pool is left
    with worker_pool(2, maxtasksperchild=1) as pool:
        print(sorted(pool.imap_unordered(work, [0.1, 5.0])))
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie waiting for its reaper is gone for our purposes
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(")")[-1].split()[0] != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_the_workers_end_with_the_command(tmp_path, sig):
    script, marker = tmp_path / "sweep.py", tmp_path / "worker.pid"
    script.write_text(SWEEP)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    parent = subprocess.Popen([sys.executable, str(script), str(marker)], env=env)
    try:
        deadline = time.monotonic() + 60
        while not (marker.exists() and marker.read_text()) and time.monotonic() < deadline:
            time.sleep(0.1)
        worker = int(marker.read_text())
        assert _alive(worker)
        parent.send_signal(sig)
        parent.wait(timeout=30)
        deadline = time.monotonic() + 15
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(worker), f"worker {worker} outlived its command ({sig.name})"
    finally:
        parent.kill()
        if marker.exists() and marker.read_text() and _alive(int(marker.read_text())):
            os.kill(int(marker.read_text()), signal.SIGKILL)


def test_a_sweep_with_replaced_workers_ends(tmp_path):
    # each task gets a fresh worker, spawned by the pool's worker-handler thread; leaving the pool must not wait
    # for a lock that a replacement took to its death
    script = tmp_path / "sweep.py"
    script.write_text(SWEEP_WITH_REPLACED_WORKERS)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    try:
        done = subprocess.run([sys.executable, str(script)], env=env, capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail("the sweep hung on leaving its pool")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[0.1, 5.0]"
