"""robot_envs in layers: the controllers, the hand and the perception geometry import and run without robosuite,
mujoco or OpenCV; the package's modules import one another in one direction; the env registers lightly.

The simulator is blocked in a fresh interpreter by a ``sys.meta_path`` finder that refuses robosuite, mujoco and
cv2 (and their submodules) with an ``ImportError``, as in a venv that lacks them.
"""

from __future__ import annotations

import ast
import subprocess
import textwrap
from pathlib import Path

import pytest

from tests.subprocesses import run_python

ROOT = Path(__file__).resolve().parents[1]
BLOCKED = ("robosuite", "mujoco", "cv2")
LIGHT_MODULES = (
    "robot_envs",
    "robot_envs.control",
    "robot_envs.control.servo",
    "robot_envs.control.handover",
    "robot_envs.hand",
    "robot_envs.perception",
    "robot_envs.perception.camera",
    "robot_envs.perception.geometry",
    "robot_envs.perception.noise",
    "robot_envs.registration",
    "robot_envs.validation",
)

#: Run first in the subprocess: a finder that refuses the simulator's modules
BLOCKER = textwrap.dedent(
    f"""
    import importlib.abc, sys

    class _NoSimulator(importlib.abc.MetaPathFinder):
        blocked = {BLOCKED!r}

        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in self.blocked:
                raise ImportError(f"{{name}} is blocked: this test runs without a simulator")
            return None

    assert not any(m.split(".")[0] in _NoSimulator.blocked for m in sys.modules), "imported before the block"
    sys.meta_path.insert(0, _NoSimulator())
    """
)


def _run(code: str, *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return run_python(code, *args, timeout=timeout)


def test_light_modules_import_and_run_without_the_simulator() -> None:
    code = BLOCKER + textwrap.dedent(
        f"""
        import importlib
        import numpy as np

        for name in {LIGHT_MODULES!r}:
            importlib.import_module(name)
        from robot_envs.control import GripperCommand, HandoverConfig, HandoverController, Phase, ServoConfig
        from robot_envs.perception.geometry import CameraIntrinsics, back_project, project

        # a scripted handover: the cup still at the origin, the gripper following the set-point, the operator
        # pushing back once the gripper touches, then letting go
        dt = 0.05
        ctl = HandoverController((0.3, 0.0, 0.0), HandoverConfig(), ServoConfig(dt=dt))
        cup, grip, t = np.zeros(3), np.array([0.0, -0.4, 0.05]), 0.0
        baseline = np.array([0.0, 0.0, 1.5])
        phases, pushed = [], 0
        for _ in range(4000):
            touching = ctl.phase in (Phase.SEEK_CONTACT, Phase.CONTACT) and np.linalg.norm(cup - grip) < 0.01
            pushed = pushed + 1 if touching or ctl.phase is Phase.GRIP else 0
            push = np.array([0.0, min(0.5 * pushed, 4.0), 0.0]) if ctl.phase is not Phase.IMPEDANCE else np.zeros(3)
            out = ctl.step(t, None if ctl.phase in (Phase.CARRY, Phase.PLACE) else cup, grip, baseline + push)
            grip, t = out.setpoint, t + dt
            phases.append(out.phase)
            if ctl.phase is Phase.DONE:
                break
        seen = list(dict.fromkeys(phases))
        assert seen[:3] == [Phase.CALIBRATE, Phase.TRACK, Phase.APPROACH], seen
        assert Phase.GRIP in seen and Phase.IMPEDANCE in seen and Phase.CARRY in seen, seen
        assert ctl.phase is Phase.DONE and out.gripper is GripperCommand.OPEN, seen
        assert np.linalg.norm(grip - ctl.target) < 0.003

        k = CameraIntrinsics.from_fovy(60.0, 640, 480)
        t_wc = np.eye(4)
        point = back_project(100.0, 200.0, 1.2, k, t_wc)
        assert np.allclose(project(point, k, t_wc)[:2], (100.0, 200.0))

        # the block is real: the scene needs robosuite and says so
        import robot_envs
        try:
            robot_envs.CupHandoverScene
        except ImportError as e:
            assert "blocked" in str(e), e
        else:
            raise AssertionError("robot_envs.CupHandoverScene imported with robosuite blocked")
        assert not [m for m in sys.modules if m.split(".")[0] in {BLOCKED!r}]
        print("ok", len(phases), "ticks")
        """
    )
    result = _run(code)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.startswith("ok"), result.stdout


def test_controller_tests_pass_without_the_simulator() -> None:
    # the controller's own test module, run by pytest in an interpreter without robosuite, mujoco and cv2
    code = BLOCKER + "import pytest\nsys.exit(pytest.main(sys.argv[1:]))"
    result = _run(code, "-q", "-p", "no:cacheprovider", "tests/test_control.py")
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert " passed" in result.stdout and "failed" not in result.stdout


def _robot_modules() -> dict[str, Path]:
    pkg = ROOT / "robot_envs"
    out = {}
    for path in pkg.rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(path: Path) -> set[str]:
    # every import, at module level or in a function, except those only for type checkers
    tree = ast.parse(path.read_text())
    skip = {
        id(n)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
        for n in ast.walk(node)
    }
    names: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def test_robot_envs_has_no_import_cycle() -> None:
    modules = _robot_modules()
    # a package's __init__ re-exporting its submodules is not an edge back up
    graph = {m: {t for t in _imports(p) if t in modules and t != m and not t.startswith(m + ".")} for m, p in modules.items()}

    def reaches(start: str, goal: str) -> bool:
        seen, todo = set(), [start]
        while todo:
            m = todo.pop()
            if m == goal:
                return True
            if m not in seen:
                seen.add(m)
                todo.extend(graph[m])
        return False

    cycles = sorted((a, b) for a, deps in graph.items() for b in deps if reaches(b, a))
    assert not cycles, f"imports that come back: {cycles}"
    # the layers: perception knows no scene, the controllers no episode
    for low in ("robot_envs.perception.pipeline", "robot_envs.control.handover", "robot_envs.control.servo"):
        for high in ("robot_envs.scene", "robot_envs.episode", "robot_envs.gym_env"):
            assert not reaches(low, high), f"{low} imports {high}"


def _entry_point_value() -> str:
    tomllib = pytest.importorskip("tomllib", reason="reading pyproject.toml needs Python 3.11's tomllib")
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return str(pyproject["project"]["entry-points"]["gymnasium.envs"]["robot_envs"])


def test_gymnasium_entry_point_registers_the_env_without_the_simulator() -> None:
    """
    The ``gymnasium.envs`` entry point of pyproject.toml registers ``robot_envs/CupHandover-v0`` and imports no
    simulator. The installed metadata is used when it has the entry point (after ``pip install -e .``); otherwise
    (an install from before the entry point) the test calls the function the entry point names, as Gymnasium < 1.0
    did at ``import gymnasium``: inside the namespace named by the entry point.
    """
    value = _entry_point_value()
    assert value == "robot_envs.registration:register_envs"
    code = BLOCKER + textwrap.dedent(
        f"""
        import importlib
        from importlib import metadata
        import gymnasium as gym
        from gymnasium.envs.registration import namespace

        assert "robot_envs/CupHandover-v0" not in gym.registry  # nothing has registered it yet
        installed = [ep for ep in metadata.entry_points(group="gymnasium.envs") if ep.name == "robot_envs"]
        if installed:
            assert installed[0].value == {value!r}, installed[0].value
            load = installed[0].load
            print("installed entry point")
        else:
            module, attr = {value!r}.split(":")
            load = lambda: getattr(importlib.import_module(module), attr)
            print("entry point not in the installed metadata: simulated from pyproject.toml")
        with namespace("robot_envs"):
            register = load()
            gym.registry.pop("robot_envs/CupHandover-v0", None)  # importing the package registered it already
            register()
        spec = gym.spec("robot_envs/CupHandover-v0")
        assert spec.entry_point == "robot_envs.gym_env:CupHandoverEnv", spec.entry_point
        assert spec.max_episode_steps is None  # the scene reports its own time limit
        register()  # a second call leaves the registration as it is
        assert gym.spec("robot_envs/CupHandover-v0") is spec
        assert not [m for m in sys.modules if m.split(".")[0] in {BLOCKED!r}]
        """
    )
    result = _run(code)
    assert result.returncode == 0, result.stdout + result.stderr


def test_make_imports_the_simulator_only_when_the_env_is_made() -> None:
    code = textwrap.dedent(
        """
        import sys
        import gymnasium as gym

        # Gymnasium 1.x's form for a package's env: the module to import, then the id
        env = gym.make("robot_envs:robot_envs/CupHandover-v0")
        from robot_envs.gym_env import CupHandoverEnv
        assert isinstance(env.unwrapped, CupHandoverEnv)
        env.close()
        print("ok")
        """
    )
    result = _run(code)
    assert result.returncode == 0, result.stdout + result.stderr
    lazy = _run(
        "import sys, gymnasium as gym, robot_envs\n"
        "assert 'robosuite' not in sys.modules and 'robot_envs.gym_env' not in sys.modules\n"
        "env = gym.make(robot_envs.ENV_ID)\n"
        "assert 'robosuite' in sys.modules\n"
        "env.close()\n"
    )
    assert lazy.returncode == 0, lazy.stdout + lazy.stderr


@pytest.mark.parametrize("package", ["robot_envs", "robot_envs.perception"])
def test_lazy_names_resolve_and_unknown_names_raise(package: str) -> None:
    import importlib

    mod = importlib.import_module(package)
    for name in mod.__all__:
        assert getattr(mod, name) is not None
    assert set(mod.__all__) <= set(dir(mod))
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        mod.Nope  # noqa: B018
