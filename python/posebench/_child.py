"""The child interpreter of `posebench.run(..., transport="exec")`: rebuilds the pickled predictor
and serves it over stdin/stdout. Run by posebench as `python -m posebench._child PAYLOAD`."""

from __future__ import annotations

import os
import pickle
import runpy
import sys
import types
from typing import Any, Dict

from .protocol import Predictor, serve
from .runs import CHILD_ENV


def main(argv: list[str]) -> None:
    if len(argv) != 2:
        print("usage: python -m posebench._child PAYLOAD", file=sys.stderr)
        raise SystemExit(2)
    with open(argv[1], "rb") as f:
        payload: Dict[str, Any] = pickle.load(f)
    for entry in reversed(payload["sys_path"]):
        if entry not in sys.path:
            sys.path.insert(0, entry)
    main_file = payload.get("main_file")
    # posebench.run() refuses to start while this is set: a script that calls it at top level
    # (outside `if __name__ == "__main__":`) would otherwise start runs without end.
    os.environ[CHILD_ENV] = "1"
    if main_file:
        # The user's script, imported as multiprocessing's spawn does: as `__mp_main__`, aliased to
        # `__main__` so that the pickle's `__main__.Class` references resolve.
        module = types.ModuleType("__mp_main__")
        module.__file__ = main_file
        sys.modules["__mp_main__"] = module
        sys.modules["__main__"] = module
        module.__dict__.update(runpy.run_path(main_file, run_name="__mp_main__"))
    predictor = pickle.loads(payload["predictor"])
    if not isinstance(predictor, Predictor):
        print(f"posebench SDK: the payload holds a {type(predictor).__name__}, not a Predictor", file=sys.stderr)
        raise SystemExit(2)
    serve(predictor)


if __name__ == "__main__":
    main(sys.argv)
