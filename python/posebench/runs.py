"""Benchmark runs from Python: `run()` evaluates a Predictor (or a built-in predictor id) with the
posebench binary; `load_run()` reads a run folder back as plain Python objects."""

from __future__ import annotations

import json
import os
import pickle
import shlex
import shutil
import subprocess
import sys
import sysconfig
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

from .protocol import Predictor, TcpServer

#: Set in the child interpreter of transport="exec" (see `_child.py`).
CHILD_ENV = "POSEBENCH_SDK_CHILD"

#: A progress callback: (stage "settled" or "scored", scene id, done, total).
ProgressFn = Callable[[str, str, int, int], None]


class RunError(RuntimeError):
    """posebench could not run (bad arguments, a bad suite, no binary): exit status 2 or worse."""


class RunFolderError(ValueError):
    """A folder that is not a finished run folder; the message names the file."""


@dataclass
class Run:
    """A finished run folder: what `posebench run` wrote, as plain Python objects.

    `summary` is the headline metrics (fractions 0-1 for AUC/VUS, degrees for `deg_mean`,
    centimetres for `sht_mean`) with `intervals_95`; `objects` one dict per evaluated object
    (scene, view, instance, category, errors, failure); `grasps` one dict per grasp trial or
    ungraspable object (None when grasps were off); `stability` one dict per tracked object of a
    sequence suite (jitter and flip rate, `docs/stability.md`; None for other suites).
    """

    path: Path
    metrics: Dict[str, Any]
    objects: List[Dict[str, Any]]
    grasps: Optional[List[Dict[str, Any]]]
    manifest: Dict[str, Any]
    stability: Optional[List[Dict[str, Any]]] = None
    exit_code: Optional[int] = None
    stdout: str = field(default="", repr=False)

    @property
    def summary(self) -> Dict[str, Any]:
        """Metrics over every object of the run."""
        return dict(self.metrics.get("summary", {}))

    @property
    def per_category(self) -> Dict[str, Dict[str, Any]]:
        """Metrics per category."""
        return dict(self.metrics.get("per_category", {}))

    @property
    def per_domain(self) -> Dict[str, Dict[str, Any]]:
        """Metrics per domain (household, logistics, supermarket)."""
        return dict(self.metrics.get("per_domain", {}))

    @property
    def stability_summary(self) -> Optional[Dict[str, Any]]:
        """A sequence run's stability numbers over every tracked object (macro mean over
        categories, with `intervals_95`), or None."""
        section = self.metrics.get("stability")
        return dict(section["summary"]) if isinstance(section, dict) else None

    @property
    def predictor(self) -> str:
        """The predictor id the run was made with."""
        return str(self.metrics.get("predictor", {}).get("id", ""))

    @property
    def failures(self) -> List[Dict[str, Any]]:
        """The objects whose prediction failed, with the reason."""
        return [o for o in self.objects if o.get("failure")]

    def objects_df(self) -> Any:
        """`objects` as a pandas DataFrame (needs pandas)."""
        return _frame(self.objects, "objects")

    def grasps_df(self) -> Any:
        """`grasps` as a pandas DataFrame, one row per object (needs pandas)."""
        if self.grasps is None:
            raise RunFolderError(f"{self.path}: no grasps.json (the run had grasps off: --grasp)")
        return _frame(self.grasps, "grasps")

    def stability_df(self) -> Any:
        """`stability` as a pandas DataFrame, one row per tracked object (needs pandas)."""
        if self.stability is None:
            raise RunFolderError(f"{self.path}: no stability.json (not a sequence suite: [sequence])")
        return _frame(self.stability, "stability")


def _frame(rows: List[Dict[str, Any]], what: str) -> Any:
    try:
        import pandas as pd
    except ImportError as e:
        raise ImportError(f"Run.{what}_df() needs pandas (pip install pandas); Run.{what} has the same rows as dicts") from e
    return pd.json_normalize(rows)


def _read_json(path: Path) -> Any:
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError as e:
        raise RunFolderError(f"{path}: missing (not a finished run folder?)") from e
    except json.JSONDecodeError as e:
        raise RunFolderError(f"{path}: not JSON: {e}") from e


def load_run(path: Union[str, Path]) -> Run:
    """Reads a run folder (`posebench run --out DIR`, or a `posebench merge` of shards)."""
    path = Path(path)
    if not path.is_dir():
        raise RunFolderError(f"{path}: not a folder")
    metrics = _read_json(path / "metrics.json")
    objects = _read_json(path / "objects.json")
    if not isinstance(metrics, dict) or not isinstance(objects, list):
        raise RunFolderError(f"{path}: metrics.json must hold an object and objects.json a list")
    grasps_path = path / "grasps.json"
    grasps = _read_json(grasps_path) if grasps_path.exists() else None
    manifest_path = path / "manifest.json"
    manifest = _read_json(manifest_path) if manifest_path.exists() else {}
    stability_path = path / "stability.json"
    stability = _read_json(stability_path) if stability_path.exists() else None
    return Run(path=path, metrics=metrics, objects=objects, grasps=grasps, manifest=manifest, stability=stability)


def find_binary(binary: Optional[Union[str, Path]] = None) -> Path:
    """The posebench binary: `binary`, else $POSEBENCH_BIN, else the one this wheel installed
    beside the interpreter, else `posebench` on PATH."""
    candidates: List[Optional[Union[str, Path]]] = [binary, os.environ.get("POSEBENCH_BIN")]
    scripts = sysconfig.get_path("scripts")
    if scripts:
        candidates.append(Path(scripts) / "posebench")
    candidates.append(shutil.which("posebench"))
    for c in candidates:
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return Path(c)
    raise RunError(
        "no posebench binary: install the posebench wheel (pip install posebench-*.whl), "
        "or pass binary= or set POSEBENCH_BIN (a build's target/release/posebench)"
    )


#: The suite files that ship with the package (a link to the checkout's `suites/`).
SUITES_DIR = Path(__file__).resolve().parent / "suites"


def suites() -> Dict[str, Path]:
    """The suites that ship with the package, by name (`smoke`, `train-validation`, ...). Suites
    that name an asset manifest (`zero-shot-20`) need the checkout's `shared/` folder beside it."""
    if not SUITES_DIR.is_dir():
        return {}
    return {p.stem: p for p in sorted(SUITES_DIR.glob("*.toml"))}


def suite_path(suite: Union[str, Path]) -> Path:
    """A suite file: `suite` itself when it exists, else the shipped suite of that name."""
    path = Path(suite)
    if path.is_file():
        return path
    shipped = suites()
    if str(suite) in shipped:
        return shipped[str(suite)]
    raise RunError(f"suite {str(suite)!r}: no such file, and not a shipped suite ({', '.join(shipped) or 'none'})")


def _exec_command(predictor: Predictor, work: Path) -> Optional[str]:
    """An `exec:` command that rebuilds `predictor` in a child interpreter, or None when it cannot
    be rebuilt there (not picklable, or its class lives in an interactive session)."""
    cls = type(predictor)
    main_file = None
    if cls.__module__ == "__main__":
        main_file = getattr(sys.modules.get("__main__"), "__file__", None)
        if main_file is None:
            return None
        main_file = str(Path(main_file).resolve())
    try:
        blob = pickle.dumps(predictor)
    except Exception:  # noqa: BLE001 - any pickling failure means: serve in this process instead
        return None
    work.mkdir(parents=True, exist_ok=True)
    payload = work / "sdk_predictor.pickle"
    path_entries = [str(Path(p).resolve()) if p else os.getcwd() for p in sys.path]
    with open(payload, "wb") as f:
        pickle.dump({"sys_path": path_entries, "main_file": main_file, "predictor": blob}, f)
    return f"exec:{shlex.quote(sys.executable)} -m posebench._child {shlex.quote(str(payload))}"


def _show_progress(stage: str, scene: str, done: int, total: int) -> None:
    if stage != "scored":
        return
    end = "\n" if done == total or not sys.stderr.isatty() else ""
    print(f"\rposebench: {done}/{total} scenes scored ({scene})", end=end, file=sys.stderr, flush=True)


def run(
    suite: Union[str, Path],
    predictor: Union[Predictor, str],
    out: Union[str, Path],
    *,
    args: Sequence[str] = (),
    transport: str = "auto",
    binary: Optional[Union[str, Path]] = None,
    progress: Union[bool, ProgressFn] = True,
    echo: bool = True,
    name: Optional[str] = None,
) -> Run:
    """Runs the benchmark `suite` (a suite file, or the name of a shipped one: `"smoke"`) on
    `predictor` into the folder `out` and returns the run.

    `predictor` is a `Predictor` instance or a predictor id of the binary (`"geometric"`,
    `"exec:..."`). An instance is evaluated over `transport`:
    - `"exec"`: posebench starts a child interpreter that unpickles the instance (its class must be
      importable there: from a module, or from the script you ran, imported as `__mp_main__` the
      way multiprocessing does; its top-level code runs again, its `if __name__ == "__main__"` block
      does not). A crashed or hung child is restarted by posebench.
    - `"tcp"`: this process serves the instance on a local TCP port while posebench runs (for
      classes defined in a notebook, or models that must stay loaded here).
    - `"auto"`: exec when the instance can be rebuilt in a child, else tcp.
    `args` are more `posebench run` options (e.g. `["--grasp"]`). `name` is what the results are
    called (table, report, `metrics.json`, history); default the instance's `name` attribute or
    class name, or the predictor id. Progress is shown on stderr
    (or passed to `progress(stage, scene_id, done, total)`); `echo` prints the results table.
    Raises RunError when posebench exits with status 2 (nothing ran); status 1 (finished with
    failures, all recorded) returns the run with `exit_code` 1.
    """
    if os.environ.get(CHILD_ENV):
        raise RunError(
            "posebench.run() was called while posebench's child interpreter imported your script: "
            "put the call under `if __name__ == \"__main__\":`"
        )
    exe = find_binary(binary)
    suite = suite_path(suite)
    out = Path(out)
    server: Optional[TcpServer] = None
    thread: Optional[threading.Thread] = None
    if isinstance(predictor, Predictor):
        if transport not in ("auto", "exec", "tcp"):
            raise ValueError(f"transport={transport!r}: expected 'auto', 'exec' or 'tcp'")
        pid = None if transport == "tcp" else _exec_command(predictor, out / "predictor_io")
        if pid is None and transport == "exec":
            raise RunError(
                f"transport='exec': {type(predictor).__name__} cannot be rebuilt in a child process "
                "(not picklable, or defined in an interactive session); use transport='tcp'"
            )
        name = name or predictor.name or type(predictor).__name__
        if pid is None:
            server = TcpServer(predictor)
            thread = threading.Thread(target=server.serve_forever, name="posebench-sdk-tcp", daemon=True)
            thread.start()
            pid = f"tcp:127.0.0.1:{server.port}"
    elif isinstance(predictor, str):
        pid = predictor
    else:
        raise TypeError(f"predictor must be a posebench.Predictor or a predictor id, got {type(predictor).__name__}")
    cmd = [str(exe), "run", str(suite), "--predictor", pid, "--out", str(out), "--progress", "json", *args]
    if name:
        cmd += ["--name", name]
    env = dict(os.environ)
    if pid.startswith("exec:"):
        env["PYTHONPATH"] = os.pathsep.join([str(Path(p).resolve()) if p else os.getcwd() for p in sys.path])
    callback: Optional[ProgressFn] = progress if callable(progress) else (_show_progress if progress else None)
    other: List[str] = []

    def read_stderr(stream: Any) -> None:
        for line in stream:
            text = line.rstrip("\n")
            if text.startswith('{"') and '"progress"' in text:
                try:
                    p = json.loads(text)
                    if callback is not None:
                        callback(str(p["progress"]), str(p["scene"]), int(p["done"]), int(p["total"]))
                    continue
                except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                    pass
            other.append(text)
            if echo:
                print(text, file=sys.stderr, flush=True)

    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    except OSError as e:
        if server is not None:
            server.close()
        raise RunError(f"cannot start {exe}: {e}") from e
    with proc:
        reader = threading.Thread(target=read_stderr, args=(proc.stderr,), daemon=True)
        reader.start()
        assert proc.stdout is not None
        stdout = proc.stdout.read()
        code = proc.wait()
        reader.join()
    if server is not None:
        server.close()
    if thread is not None:
        thread.join(timeout=5)
    if echo and stdout:
        print(stdout, end="")
    if code not in (0, 1):
        tail = "\n".join(other[-20:])
        raise RunError(f"posebench run exited with status {code}:\n{tail}")
    result = load_run(out)
    result.exit_code = code
    result.stdout = stdout
    return result
