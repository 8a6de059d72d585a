"""robosuite's log with the handover env: importing, building, resetting and stepping it logs nothing from robosuite,
and the filter that drops robosuite's import notices (:mod:`robot_envs.logs`) drops nothing else.

Each check that imports robosuite runs in a fresh interpreter: robosuite logs its notices once, at its first import.
A handler attached to robosuite's logger before anything is imported receives every record that gets past the
logger's filters, which is what robosuite's console handler would print.
"""

from __future__ import annotations

import json
import logging
import textwrap
from pathlib import Path

import pytest

from robot_envs.logs import IMPORT_NOTICES, NOTICE_FILTER, ROBOSUITE_LOGGER, SHOW_NOTICES_VARIABLE, RobosuiteNoticeFilter
from tests.subprocesses import run_python

ROOT = Path(__file__).resolve().parents[1]

#: Run first in the subprocess: record what robosuite's logger lets through, from before robot_envs is imported
RECORDER = textwrap.dedent(
    f"""
    import json, logging, sys

    records = []

    class _Recorder(logging.Handler):
        def emit(self, record):
            records.append([record.levelname, record.getMessage()])

    logging.getLogger({ROBOSUITE_LOGGER!r}).addHandler(_Recorder(logging.DEBUG))
    """
)


def _run(code: str, show_notices: bool = False) -> tuple[list[list[str]], str]:
    """The robosuite records that ``code`` let through (printed as the last stdout line by ``code``), and stderr."""
    script = RECORDER + textwrap.dedent(code) + "\nprint(json.dumps(records))\n"
    proc = run_python(script, env={SHOW_NOTICES_VARIABLE: "1" if show_notices else None})
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stderr


def test_filter_drops_only_the_notices() -> None:
    notice = logging.LogRecord(ROBOSUITE_LOGGER, logging.WARNING, "macros.py", 57, IMPORT_NOTICES[0], None, None)
    assert not NOTICE_FILTER.filter(notice)
    # the same words as an error, and any other warning, pass
    error = logging.LogRecord(ROBOSUITE_LOGGER, logging.ERROR, "macros.py", 57, IMPORT_NOTICES[0], None, None)
    other = logging.LogRecord(ROBOSUITE_LOGGER, logging.WARNING, "robot.py", 151, "The config has defined ...", None, None)
    assert NOTICE_FILTER.filter(error) and NOTICE_FILTER.filter(other)
    # %-style arguments are matched after formatting, as robosuite's handler prints them
    formatted = logging.LogRecord(ROBOSUITE_LOGGER, logging.INFO, "f.py", 1, "Loading %s from: %s", ("x", "y"), None)
    assert NOTICE_FILTER.filter(formatted)
    assert not RobosuiteNoticeFilter(("Loading x",)).filter(formatted)


def test_import_notices_exist_and_the_variable_shows_them() -> None:
    pytest.importorskip("robosuite")
    shown, _ = _run("import robot_envs\nimport robosuite\n", show_notices=True)
    assert [m for level, m in shown if level == "WARNING" and m.startswith(IMPORT_NOTICES)], shown
    quiet, stderr = _run("import robot_envs\nimport robosuite\n")
    assert quiet == [] and "[robosuite" not in stderr, (quiet, stderr)


def test_building_resetting_and_stepping_the_env_logs_nothing() -> None:
    pytest.importorskip("robosuite")
    pytest.importorskip("cv2")
    records, stderr = _run(
        """
        import gymnasium as gym
        import numpy as np
        from robot_envs.scene import CupHandoverScene, SceneConfig

        def parts(scene):
            # the controller config holds the robot's one part, the arm (BASIC's humanoid parts trimmed)
            return set(scene.robots[0].composite_controller_config["body_parts"])

        # a part config swapped in for BASIC's arm
        scene = CupHandoverScene(SceneConfig(arm_controller="JOINT_POSITION"), seed=0)
        assert parts(scene) == {"right"}
        scene.reset(seed=1)
        scene.step(np.zeros(scene.action_dim))
        scene.close()
        # the task env on BASIC's own arm (OSC_POSE), reset twice
        env = gym.make("robot_envs/CupHandover-v0")
        env.reset(seed=0)
        assert parts(env.unwrapped.episode.scene) == {"right"}
        env.step(env.action_space.sample())
        env.reset(seed=1)
        env.close()
        """
    )
    assert records == [], records
    assert "[robosuite" not in stderr and "WARNING" not in stderr, stderr
