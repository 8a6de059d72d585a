"""``python -m benchmarks.core pack FOLDER``: see :mod:`benchmarks.core.store`."""

from benchmarks.core.store import main

main()
