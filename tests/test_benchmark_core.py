"""The benchmark core: the run store reads a packed campaign as if its files were loose, and figures stay small."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from benchmarks.core import ARCHIVE, RunStore, fmt, glob_runs, pack, prune_checkpoints, run_exists, run_text
from benchmarks.core.store import log_text, take_out, unpack

ROOT = Path(__file__).resolve().parents[1]


def _campaign(root: Path) -> RunStore:
    store = RunStore(root)
    store.save(
        {"env_id": "CartPole-v1", "score": 1.5},
        "CartPole-v1",
        "a3c",
        0,
        episodes=[(96, 0.5, 10.0, 12)],
        header=("env_steps", "seconds", "return", "length"),
    )
    store.save({"env_id": "MinAtar/Breakout-v1", "error": "boom"}, "MinAtar/Breakout-v1", "a3c", 1)
    (root / "log.jsonl").write_text('{"a": 1}\n')
    return store


def test_a_packed_campaign_reads_as_it_did_loose(tmp_path):
    store = _campaign(tmp_path)
    loose = (store.records(), store.episodes("CartPole-v1", "a3c", 0), glob_runs(tmp_path, "runs/*/*/seed*.json"))
    archive, n = pack(tmp_path)
    assert n == 4 and archive.name == ARCHIVE and not (tmp_path / "runs").exists() and not (tmp_path / "log.jsonl").exists()
    assert (store.records(), store.episodes("CartPole-v1", "a3c", 0), glob_runs(tmp_path, "runs/*/*/seed*.json")) == loose
    # the MinAtar task's "/" makes its record one folder deeper: "**" finds both, "*/*" only the CartPole one
    assert len(glob_runs(tmp_path, "runs/**")) == 3 and len(loose[2]) == 1
    assert [r["status"] for r in store.records()] == ["ok", "failed"]  # a status from "error" alone
    assert store.finished("CartPole-v1", "a3c", 0)["score"] == 1.5 and store.finished("MinAtar/Breakout-v1", "a3c", 1) is None
    assert store.episodes("CartPole-v1", "a3c", 0) == [(96.0, 0.5, 10.0, 12.0)]
    assert log_text(tmp_path / "log.jsonl") == '{"a": 1}\n'
    with pytest.raises(FileNotFoundError, match="neither a file nor a member"):
        run_text(tmp_path / "runs" / "nothing.json")


def test_packing_again_merges_new_runs_and_is_deterministic(tmp_path):
    store = _campaign(tmp_path)
    pack(tmp_path)
    first = (tmp_path / ARCHIVE).read_bytes()
    # a resumed campaign writes a new run and a newer copy of an old one loose; loose wins, packing merges
    store.save({"score": 2.0}, "CartPole-v1", "a3c", 0)
    store.save({"score": 3.0}, "CartPole-v1", "a3c", 5)
    (tmp_path / "log.jsonl").write_text('{"a": 2}\n')
    assert store.load("CartPole-v1", "a3c", 0)["score"] == 2.0
    assert log_text(tmp_path / "log.jsonl") == '{"a": 1}\n{"a": 2}\n'  # a log is its packed part, then the loose one
    pack(tmp_path)
    assert store.load("CartPole-v1", "a3c", 0)["score"] == 2.0 and store.load("CartPole-v1", "a3c", 5)["score"] == 3.0
    assert log_text(tmp_path / "log.jsonl") == '{"a": 1}\n{"a": 2}\n'
    assert store.episodes("CartPole-v1", "a3c", 0) == [(96.0, 0.5, 10.0, 12.0)]  # the CSV kept its packed copy
    # the same files give the same bytes (no time stamps)
    other = tmp_path / "other"
    _campaign(other)
    pack(other)
    assert (other / ARCHIVE).read_bytes() == first


def test_take_out_and_unpack_give_the_loose_files_back(tmp_path):
    store = _campaign(tmp_path)
    pack(tmp_path)
    take_out(tmp_path / "log.jsonl")
    assert (tmp_path / "log.jsonl").read_text() == '{"a": 1}\n' and log_text(tmp_path / "log.jsonl") == '{"a": 1}\n'
    assert unpack(tmp_path) == 3 and not (tmp_path / ARCHIVE).exists()
    assert json.loads(store.record_path("CartPole-v1", "a3c", 0).read_text())["score"] == 1.5
    assert run_exists(store.episodes_path("CartPole-v1", "a3c", 0))


def test_the_command_line_packs_and_refuses_what_is_not_a_folder(tmp_path):
    _campaign(tmp_path)
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks.core", "pack", str(tmp_path)], cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 0 and "4 files packed" in done.stdout and not done.stderr
    bad = subprocess.run(
        [sys.executable, "-m", "benchmarks.core", "pack", str(tmp_path / "missing")], cwd=ROOT, capture_output=True, text=True
    )
    assert bad.returncode == 2 and "is not a folder" in bad.stderr


def test_prune_keeps_the_newest_checkpoints(tmp_path):
    for steps in (100, 1000, 300, 20):
        (tmp_path / f"model_{steps}_steps.zip").write_bytes(b"")
    (tmp_path / "model_x_steps.zip").write_bytes(b"")  # not a checkpoint of the callback's: left alone
    prune_checkpoints(tmp_path, keep=2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model_1000_steps.zip", "model_300_steps.zip", "model_x_steps.zip"]


def test_fmt_says_missing_for_none_and_nan():
    assert fmt(None, ".1f") == "-" and fmt(float("nan"), ".1f", missing="n/a") == "n/a" and fmt(2.345, ".2f") == "2.35"


def test_a_figure_is_a_palette_png_written_only_when_its_pixels_change(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    from benchmarks.core.figures import save_figure

    def draw(scale: float) -> Path:
        fig, ax = plt.subplots()
        ax.plot(np.arange(50), scale * np.sin(np.arange(50) / 5))
        path = save_figure(fig, tmp_path / "f.png", dpi=60)
        plt.close(fig)
        return path

    path = draw(1.0)
    assert Image.open(path).mode == "P"
    stamp = path.stat().st_mtime_ns
    draw(1.0)
    assert path.stat().st_mtime_ns == stamp  # the same data: the file is not written again
    before = path.read_bytes()
    draw(2.0)
    assert path.read_bytes() != before


def test_tracked_results_stay_small():
    """The results the repository tracks (reports, summaries, packed per-run files, the docs' figures): <= 15 MB."""
    listed = subprocess.run(["git", "ls-files", "-z", "benchmarks/results"], cwd=ROOT, capture_output=True, check=False)
    if listed.returncode != 0:
        pytest.skip("not a git checkout")
    sizes = [(ROOT / name).stat().st_size for name in listed.stdout.decode().split("\0") if name and (ROOT / name).is_file()]
    assert sum(sizes) <= 15e6, f"tracked benchmarks/results holds {sum(sizes) / 1e6:.1f} MB (at most 15 MB)"


def test_a_carried_checkpoint_goes_to_a_fresh_machine_and_is_replaced_as_the_run_advances(tmp_path):
    from benchmarks.core import carry_checkpoint, drop_carried, restore_checkpoint

    run, carried = tmp_path / "run" / "checkpoints", tmp_path / "carried"
    run.mkdir(parents=True)
    assert carry_checkpoint(run, "atari/pong_x_s0", carried, compact=None) is None  # nothing to carry yet
    for steps in (100, 200):
        (run / f"model_{steps}_steps.zip").write_bytes(str(steps).encode())
    copy = carry_checkpoint(run, "atari/pong_x_s0", carried, compact=None)
    assert copy == carried / "atari" / "pong_x_s0" / "model_200_steps.zip" and copy.read_bytes() == b"200"
    (run / "model_300_steps.zip").write_bytes(b"300")
    carry_checkpoint(run, "atari/pong_x_s0", carried, compact=None)
    assert [p.name for p in (carried / "atari" / "pong_x_s0").iterdir()] == ["model_300_steps.zip"]  # one per run
    fresh = tmp_path / "fresh" / "checkpoints"
    assert restore_checkpoint(fresh, "atari/pong_x_s0", carried, compact=None) == fresh / "model_300_steps.zip"
    assert (fresh / "model_300_steps.zip").read_bytes() == b"300"
    assert restore_checkpoint(run, "atari/pong_x_s0", carried, compact=None) is None  # the run's own is as new: kept
    assert restore_checkpoint(fresh, "atari/other", carried, compact=None) is None
    drop_carried("atari/pong_x_s0", carried, compact=None)
    assert not (carried / "atari" / "pong_x_s0").exists()


def test_the_main_job_timer_runs_the_command_in_a_fresh_folder_and_reports_it(tmp_path):
    from benchmarks import main_job

    main_job.main(["--out", str(tmp_path), "--", "--version"])
    result = json.loads((tmp_path / "main_job.json").read_text())
    assert result["command"] == "noisy-a3c --version" and result["returncode"] == 0 and result["wall_s"] > 0
    assert "noisy-a3c --version" in (tmp_path / "main_job.md").read_text()
    with pytest.raises(SystemExit):
        main_job.main(["--out", str(tmp_path), "--", "train", "--env", "NoSuchEnv-v0"])


def test_a_compact_checkpoint_loads_with_half_precision_weights_and_a_fresh_optimizer(tmp_path) -> None:
    import torch
    from stable_baselines3 import PPO

    from benchmarks.core import carry_checkpoint, is_compact, restore_checkpoint

    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    run = tmp_path / "run" / "checkpoints"
    run.mkdir(parents=True)
    model.save(run / "model_64_steps.zip")
    carried, compact = tmp_path / "carried", tmp_path / "compact"
    carry_checkpoint(run, "atari/x_s0", carried, compact=compact)
    small = compact / "atari/x_s0/model_64_steps.zip"
    assert is_compact(small) and not is_compact(run / "model_64_steps.zip")
    assert small.stat().st_size < (run / "model_64_steps.zip").stat().st_size
    loaded = PPO.load(small, device="cpu")
    for name, value in model.policy.state_dict().items():
        got = loaded.policy.state_dict()[name]
        assert got.dtype == value.dtype  # cast back to float32 on load
        torch.testing.assert_close(got, value.half().to(value.dtype))
    assert loaded.policy.optimizer.state_dict()["state"] == {}  # the moments start afresh
    assert loaded.policy.optimizer.param_groups[0]["lr"] == model.policy.optimizer.param_groups[0]["lr"]
    # on a machine without the full copy, the compact one is restored; the full one is taken where both are
    fresh = tmp_path / "fresh"
    import shutil

    shutil.rmtree(carried)
    assert restore_checkpoint(fresh, "atari/x_s0", carried, compact=compact) == fresh / "model_64_steps.zip"
    assert is_compact(fresh / "model_64_steps.zip")
    carry_checkpoint(run, "atari/x_s0", carried, compact=compact)
    other = tmp_path / "other"
    restore_checkpoint(other, "atari/x_s0", carried, compact=compact)
    assert not is_compact(other / "model_64_steps.zip")
