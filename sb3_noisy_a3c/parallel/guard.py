"""The main-module guard check of the parallel learners: a spawned learner imports ``__main__`` again."""

from __future__ import annotations

import ast
import inspect
import os
import sys
from pathlib import Path
from typing import Any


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
    main_file = os.path.abspath(str(path))

    def is_main_script(code: Any, name: object) -> bool:
        # the main script's own top level: code exec'd under __name__ == "__main__" from elsewhere (a test running
        # a README snippet, say) is not what the learners run again
        return code.co_name == "<module>" and name == "__main__" and os.path.abspath(code.co_filename) == main_file

    frame = inspect.currentframe()
    while frame is not None and not is_main_script(frame.f_code, frame.f_globals.get("__name__")):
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
