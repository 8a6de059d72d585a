"""The main-module guard check of the parallel learners: a spawned learner imports ``__main__`` again."""

from __future__ import annotations

import ast
import inspect
import sys
from pathlib import Path


def _guarded_lines(path: str) -> list[tuple[int, int]] | None:
    """Line ranges of the ``if __name__ == "__main__":`` blocks of a script, or None if it cannot be read."""
    try:
        tree = ast.parse(Path(path).read_text(), filename=path)
    except (OSError, SyntaxError, ValueError):
        return None

    def is_main_test(test: ast.expr) -> bool:
        if not (isinstance(test, ast.Compare) and len(test.ops) == 1 and isinstance(test.ops[0], ast.Eq)):
            return False
        sides = [test.left, test.comparators[0]]
        names = [side for side in sides if isinstance(side, ast.Name) and side.id == "__name__"]
        constants = [side for side in sides if isinstance(side, ast.Constant) and side.value == "__main__"]
        return len(names) == 1 and len(constants) == 1

    return [
        (node.lineno, node.end_lineno or node.lineno)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and is_main_test(node.test)
    ]


def unguarded_main() -> str | None:
    """
    The main script's path when the caller runs this from the script's top level outside
    ``if __name__ == "__main__":``, else None. Every learner process runs the main script again, as
    multiprocessing's children do: a script that starts training at its top level would start it again
    in each learner, which multiprocessing refuses there, so the learners die at start-up.
    """
    path = getattr(sys.modules.get("__main__"), "__file__", None)
    if path is None:  # an interactive session or ``python -c``: nothing is run again
        return None
    frame = inspect.currentframe()
    while frame is not None and not (frame.f_code.co_name == "<module>" and frame.f_globals.get("__name__") == "__main__"):
        frame = frame.f_back
    if frame is None:  # the main script is not on the stack (a thread, a callback of an event loop)
        return None
    blocks = _guarded_lines(str(path))
    if blocks is None:  # no source to read: nothing to say
        return None
    line = frame.f_lineno
    return None if any(first <= line <= last for first, last in blocks) else str(path)


def check_main_guard() -> None:
    """Raise a RuntimeError, before any learner starts, where :func:`unguarded_main` finds the caller unguarded."""
    path = unguarded_main()
    if path is not None:
        raise RuntimeError(
            f"n_workers > 1 starts learner processes, and each runs the main script ({path}) again: this script "
            'calls learn() at its top level, outside `if __name__ == "__main__":`, so every learner would start '
            "training again (and multiprocessing stops it there). Put the code that builds and trains the model "
            "under that guard (as in the README), or use n_workers=1"
        )
