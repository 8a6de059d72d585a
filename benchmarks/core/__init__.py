"""What every benchmark script repeats, in one place: the results folder, the run store (loose files while a
campaign runs, one compressed archive per campaign once it is done), the subprocess runner, the formatters and
the checkpoint helpers of resumable training. Each script under ``benchmarks/`` keeps only its own experiment.
"""

from benchmarks.core.checkpoints import (
    CARRIED_DIR,
    carry_checkpoint,
    drop_carried,
    is_compact,
    prune_checkpoints,
    restore_checkpoint,
)
from benchmarks.core.child import run_json_child
from benchmarks.core.fmt import fmt
from benchmarks.core.paths import RESULTS_DIR, results_dir
from benchmarks.core.store import ARCHIVE, RunStore, glob_runs, pack, run_exists, run_text

__all__ = [
    "ARCHIVE",
    "CARRIED_DIR",
    "RESULTS_DIR",
    "RunStore",
    "carry_checkpoint",
    "drop_carried",
    "fmt",
    "glob_runs",
    "is_compact",
    "pack",
    "prune_checkpoints",
    "restore_checkpoint",
    "results_dir",
    "run_exists",
    "run_json_child",
    "run_text",
]
