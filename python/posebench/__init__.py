"""posebench for Python: evaluate a pose model on the posebench benchmark.

    import posebench

    class MyModel(posebench.Predictor):
        def predict(self, frame):
            return [posebench.Estimate(o.instance_id, R, t_m, size_m) for o in frame.objects]

    run = posebench.run("smoke", MyModel(), out="runs/mine")
    print(run.summary["AUC_IoU50"])

`Predictor` and `serve` speak the process protocol (docs/protocol.md); `run` drives the posebench
binary that the wheel installs; `load_run` reads a run folder. See docs/python.md.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from ._png import PngError, read_png
from .estimate import Estimate, EstimateError
from .frame import Frame, FrameError, Intrinsics, ObjectQuery, SequenceInfo
from .protocol import PROTOCOL, Predictor, ProtocolError, TcpServer, serve
from .runs import Run, RunError, RunFolderError, find_binary, load_run, run, suite_path, suites

try:
    __version__ = version("posebench")
except PackageNotFoundError:  # imported from a source checkout
    __version__ = "0+source"

__all__ = [
    "PROTOCOL",
    "Estimate",
    "EstimateError",
    "Frame",
    "FrameError",
    "Intrinsics",
    "ObjectQuery",
    "PngError",
    "Predictor",
    "ProtocolError",
    "Run",
    "RunError",
    "RunFolderError",
    "SequenceInfo",
    "TcpServer",
    "find_binary",
    "load_run",
    "read_png",
    "run",
    "serve",
    "suite_path",
    "suites",
]
