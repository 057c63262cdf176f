"""Tests of the posebench Python SDK, run by scripts/test in a fresh virtual environment with the
wheel installed: the PNG decoder, estimate checks, the protocol session, the stdio and TCP
transports against real processes, and `posebench.run` / `load_run` on the smoke suite, checked
against the same predictor run through `exec:` by hand."""

from __future__ import annotations

import io
import json
import os
import struct
import subprocess
import sys
import tempfile
import unittest
import zlib
from pathlib import Path
from typing import Any, Dict, List

import numpy as np

import posebench
from posebench.protocol import Session

ROOT = Path(__file__).resolve().parents[2]
SMOKE = str(ROOT / "suites" / "smoke.toml")
sys.path.insert(0, str(ROOT / "examples" / "python"))
from posebench_client import DepthBaseline, fit_box  # noqa: E402


def _png(image: np.ndarray, filters: List[int]) -> bytes:
    """A PNG of `image` (H, W) or (H, W, C) uint8 with row y filtered by filters[y % len]."""
    h, w = image.shape[:2]
    c = 1 if image.ndim == 2 else image.shape[2]
    color = {1: 0, 2: 4, 3: 2, 4: 6}[c]
    rows = image.reshape(h, w * c).astype(np.int32)
    raw = bytearray()
    prev = np.zeros(w * c, dtype=np.int32)
    for y in range(h):
        f = filters[y % len(filters)]
        x = rows[y]
        a = np.concatenate([np.zeros(c, dtype=np.int32), x[:-c]])
        cc = np.concatenate([np.zeros(c, dtype=np.int32), prev[:-c]])
        if f == 0:
            pred = np.zeros_like(x)
        elif f == 1:
            pred = a
        elif f == 2:
            pred = prev
        elif f == 3:
            pred = (a + prev) // 2
        else:
            p = a + prev - cc
            pa, pb, pc = np.abs(p - a), np.abs(p - prev), np.abs(p - cc)
            pred = np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, prev, cc))
        raw.append(f)
        raw.extend(((x - pred) & 0xFF).astype(np.uint8).tobytes())
        prev = x

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 8, color, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(bytes(raw))) + chunk(b"IEND", b"")


class PngTests(unittest.TestCase):
    def test_every_filter_and_colour_type_round_trips(self) -> None:
        rng = np.random.default_rng(7)
        with tempfile.TemporaryDirectory() as d:
            for shape in [(9, 13), (9, 13, 3), (5, 7, 4), (6, 4, 2)]:
                image = rng.integers(0, 256, size=shape, dtype=np.uint8)
                for filters in [[0], [1], [2], [3], [4], [0, 1, 2, 3, 4]]:
                    path = Path(d) / "x.png"
                    path.write_bytes(_png(image, filters))
                    np.testing.assert_array_equal(posebench.read_png(path), image, err_msg=f"{shape} {filters}")

    def test_a_bad_file_is_named(self) -> None:
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / "bad.png"
            path.write_bytes(b"not a png at all")
            with self.assertRaisesRegex(posebench.PngError, "bad.png: not a PNG"):
                posebench.read_png(path)
            good = _png(np.zeros((4, 4), dtype=np.uint8), [0])
            path.write_bytes(good[:-30])
            with self.assertRaisesRegex(posebench.PngError, "bad.png"):
                posebench.read_png(path)


def _rot_z(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


class EstimateTests(unittest.TestCase):
    def ok(self, **kw: Any) -> Dict[str, Any]:
        args: Dict[str, Any] = {"instance_id": 3, "R": _rot_z(30), "t_m": [0.0, 0.1, 0.9], "size_m": [0.1, 0.2, 0.1]}
        args.update(kw)
        return posebench.Estimate(**args).to_message({3})

    def test_a_good_estimate_is_sent_unchanged(self) -> None:
        m = self.ok()
        self.assertEqual(m["R"], _rot_z(30).tolist())
        self.assertEqual(m["score"], 1.0)
        json.dumps(m, allow_nan=False)

    def test_bad_shapes_nan_and_non_rotations_are_named(self) -> None:
        cases: List[tuple[Dict[str, Any], str]] = [
            ({"R": np.eye(2)}, r"R has shape \(2, 2\), expected \(3, 3\)"),
            ({"t_m": [0.0, 1.0]}, r"t_m has shape \(2,\)"),
            ({"size_m": [[0.1, 0.1, 0.1]]}, r"size_m has shape \(1, 3\)"),
            ({"t_m": [0.0, float("nan"), 1.0]}, r"t_m \[0.0, nan, 1.0\] is not finite"),
            ({"R": np.diag([1.0, 1.0, -1.0])}, "determinant -1 .*reflection"),
            ({"R": np.eye(3) * 1.1}, "R is not a rotation"),
            ({"size_m": [0.1, 0.0, 0.1]}, "must be positive"),
            ({"score": float("inf")}, "score inf is not finite"),
            ({"R": "eye"}, "R is not numeric"),
            ({"instance_id": 4}, r"instance 4 was not asked for \(asked: \[3\]\)"),
            ({"instance_id": 3.0}, "instance_id must be an int"),
        ]
        for kw, pattern in cases:
            with self.subTest(kw=kw), self.assertRaisesRegex(posebench.EstimateError, pattern):
                self.ok(**kw)

    def test_float32_rounding_is_projected_onto_a_rotation(self) -> None:
        r32 = (_rot_z(30) + 2e-5).astype(np.float32)
        m = self.ok(R=r32)
        r = np.array(m["R"])
        self.assertLess(np.abs(r.T @ r - np.eye(3)).max(), 1e-12)
        self.assertLess(np.abs(r - _rot_z(30)).max(), 1e-4)


class _Scripted(posebench.Predictor):
    """Returns what it is told to, per frame."""

    def __init__(self, make: Any) -> None:
        self.make = make

    def predict(self, frame: posebench.Frame) -> Any:
        return self.make(frame)


def _frame_files(d: Path) -> Dict[str, Any]:
    """A predict message with real frame files: a 6x8 depth plane at 1 m, one square mask."""
    depth = np.full((6, 8), 1.0, dtype=np.float32)
    np.save(d / "depth.npy", depth)
    mask = np.zeros((6, 8), dtype=np.uint8)
    mask[1:5, 2:6] = 255
    (d / "mask_3.png").write_bytes(_png(mask, [2]))
    (d / "rgb.png").write_bytes(_png(np.full((6, 8, 3), 90, dtype=np.uint8), [1]))
    return {
        "type": "predict",
        "id": 5,
        "scene_id": "s",
        "view": "v",
        "rgb_png": str(d / "rgb.png"),
        "depth_npy": str(d / "depth.npy"),
        "intrinsics": {"width": 8, "height": 6, "fx": 10.0, "fy": 10.0, "cx": 3.5, "cy": 2.5},
        "world_from_camera": {"R": np.eye(3).tolist(), "t_m": [0.0, 0.0, 0.0]},
        "objects": [{"instance_id": 3, "category": "mug", "bbox_xywh": [2, 1, 4, 4], "mask_png": str(d / "mask_3.png")}],
    }


class SessionTests(unittest.TestCase):
    def setUp(self) -> None:
        self.dir = tempfile.TemporaryDirectory()
        self.msg = _frame_files(Path(self.dir.name))
        self.log = io.StringIO()

    def tearDown(self) -> None:
        self.dir.cleanup()

    def reply(self, make: Any) -> Dict[str, Any]:
        r = Session(_Scripted(make), self.log).handle(self.msg)
        assert r is not None
        return r

    def test_hello_and_a_protocol_mismatch(self) -> None:
        s = Session(_Scripted(lambda f: []), self.log)
        self.assertEqual(s.handle({"type": "hello", "protocol": 1}), {"type": "hello", "protocol": 1, "name": "_Scripted"})
        bad = s.handle({"type": "hello", "protocol": 2})
        assert bad is not None
        self.assertEqual(bad["type"], "error")
        self.assertIn("posebench speaks protocol 2, this SDK protocol 1", bad["message"])
        self.assertIsInstance(s.fatal, posebench.ProtocolError)

    def test_the_frame_arrays_are_what_was_written(self) -> None:
        seen: Dict[str, Any] = {}

        def look(f: posebench.Frame) -> List[posebench.Estimate]:
            seen["rgb"], seen["depth"], seen["mask"] = f.rgb, f.depth_m, f.objects[0].mask
            seen["K"], seen["points"] = f.intrinsics.K, f.points_m(f.objects[0].mask)
            return [posebench.Estimate(3, np.eye(3), [0, 0, 1], [0.1, 0.1, 0.1])]

        r = self.reply(look)
        self.assertEqual(r["type"], "prediction")
        self.assertEqual(r["id"], 5)
        self.assertEqual([o["instance_id"] for o in r["objects"]], [3])
        self.assertEqual(seen["rgb"].shape, (6, 8, 3))
        self.assertEqual(int(seen["rgb"][0, 0, 0]), 90)
        self.assertEqual(seen["depth"].dtype, np.float32)
        self.assertEqual(int(seen["mask"].sum()), 16)
        self.assertEqual(seen["points"].shape, (16, 3))
        self.assertAlmostEqual(float(seen["points"][:, 2].mean()), 1.0)

    def test_an_invalid_estimate_becomes_a_named_failure_and_a_raise_fails_the_frame(self) -> None:
        r = self.reply(lambda f: [posebench.Estimate(3, np.eye(3), [0, 0, float("nan")], [0.1, 0.1, 0.1])])
        self.assertEqual(r["objects"], [])
        self.assertEqual(r["failures"][0]["instance_id"], 3)
        self.assertIn("t_m [0.0, 0.0, nan] is not finite", r["failures"][0]["message"])

        def boom(f: posebench.Frame) -> List[posebench.Estimate]:
            raise RuntimeError("CUDA out of memory")

        r = self.reply(boom)
        self.assertEqual(r, {"type": "error", "id": 5, "message": "RuntimeError: CUDA out of memory"})
        self.assertIn("Traceback", self.log.getvalue())

    def test_declined_objects_carry_their_reason(self) -> None:
        def decline(f: posebench.Frame) -> List[posebench.Estimate]:
            f.decline(3, "too few points")
            return []

        self.assertEqual(self.reply(decline)["failures"], [{"instance_id": 3, "message": "too few points"}])


class StdioTests(unittest.TestCase):
    def test_a_wrong_protocol_gets_an_error_reply_and_exit_status_2(self) -> None:
        p = subprocess.run(
            [sys.executable, "-m", "posebench", "serve", "posebench_client:DepthBaseline"],
            input='{"type": "hello", "protocol": 99}\n',
            capture_output=True,
            text=True,
            cwd=ROOT / "examples" / "python",
            timeout=60,
        )
        self.assertEqual(p.returncode, 2, p.stderr)
        reply = json.loads(p.stdout.splitlines()[0])
        self.assertEqual(reply["type"], "error")
        self.assertIn("protocol 99", reply["message"])

    def test_version(self) -> None:
        p = subprocess.run([sys.executable, "-m", "posebench", "version"], capture_output=True, text=True, timeout=60)
        self.assertEqual(p.returncode, 0)
        self.assertIn("protocol 1", p.stdout)


def _comparable(run: posebench.Run) -> Dict[str, Any]:
    """A run's results without what depends on the clock or the predictor's name."""
    summary = {k: v for k, v in run.summary.items() if not k.startswith("time_ms")}
    return {"summary": summary, "objects": run.objects}


class NaNModel(posebench.Predictor):
    """Every other object gets a NaN translation; the SDK stops it before it is sent."""

    def predict(self, frame: posebench.Frame) -> List[posebench.Estimate]:
        return [
            posebench.Estimate(o.instance_id, np.eye(3), [0.0, 0.0, float("nan") if k % 2 else 1.0], [0.1, 0.1, 0.1])
            for k, o in enumerate(frame.objects)
        ]


class HoldFirst(posebench.Predictor):
    """Tracking: each object's box from the depth baseline in the first frame it is seen, then held
    in the world frame (carried into each later camera by the known camera pose). Records the
    sequence frames in the order they came."""

    def __init__(self) -> None:
        super().__init__()
        self.world: Dict[Any, Any] = {}
        self.seen: List[Any] = []

    def predict(self, frame: posebench.Frame) -> List[posebench.Estimate]:
        s = frame.sequence
        assert s is not None, "a sequence suite's frames carry `sequence`"
        self.seen.append((s.id, s.frame_index))
        if s.frame_index == 0:
            self.world = {}
        out = []
        for o in frame.objects:
            key = (s.id, o.instance_id)
            if key not in self.world:
                pts = frame.points_m(o.mask)
                if len(pts) < 30:
                    continue
                r, t, size = fit_box(pts, frame.up_camera)
                cam = np.eye(4)
                cam[:3, :3], cam[:3, 3] = r, t
                self.world[key] = (frame.world_from_camera @ cam, size)
            world, size = self.world[key]
            cam = np.linalg.inv(frame.world_from_camera) @ world
            out.append(posebench.Estimate(o.instance_id, cam[:3, :3], cam[:3, 3], size))
        return out


class RunTests(unittest.TestCase):
    """The smoke suite through the installed binary."""

    tmp: tempfile.TemporaryDirectory[str]
    dir: Path
    by_hand: posebench.Run

    @classmethod
    def setUpClass(cls) -> None:
        cls.tmp = tempfile.TemporaryDirectory()
        cls.dir = Path(cls.tmp.name)
        # By hand: the binary with `exec:` of the example client.
        cmd = f"exec:{sys.executable} {ROOT / 'examples' / 'python' / 'posebench_client.py'}"
        binary = str(posebench.find_binary())
        p = subprocess.run(
            [binary, "run", SMOKE, "--predictor", cmd, "--out", str(cls.dir / "by-hand")],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert p.returncode == 0, p.stderr
        cls.by_hand = posebench.load_run(cls.dir / "by-hand")

    @classmethod
    def tearDownClass(cls) -> None:
        cls.tmp.cleanup()

    def test_the_installed_binary_is_the_wheels(self) -> None:
        self.assertEqual(posebench.find_binary().parent, Path(sys.executable).parent)

    def test_run_over_exec_equals_the_same_predictor_by_hand(self) -> None:
        events: List[Any] = []
        run = posebench.run(SMOKE, DepthBaseline(), out=self.dir / "sdk-exec", transport="exec", progress=lambda *e: events.append(e), echo=False)
        self.assertEqual(run.exit_code, 0)
        self.assertEqual(_comparable(run), _comparable(self.by_hand))
        self.assertGreater(run.summary["n_objects"], 20)
        self.assertEqual([e[2] for e in events if e[0] == "scored"], [1, 2, 3])

    def test_run_over_tcp_in_this_process_equals_it_too(self) -> None:
        run = posebench.run(SMOKE, DepthBaseline(), out=self.dir / "sdk-tcp", transport="tcp", progress=False, echo=False)
        self.assertEqual(_comparable(run), _comparable(self.by_hand))
        self.assertEqual(run.predictor, "numpy-reference-client", "the predictor's name, not its tcp: id")

    def test_load_run_gives_plain_objects_and_a_dataframe_when_pandas_is_there(self) -> None:
        run = posebench.load_run(self.dir / "by-hand")
        self.assertIsInstance(run.objects[0]["rot_err_deg"], float)
        self.assertEqual(set(run.per_domain), {"household", "logistics", "supermarket"})
        self.assertIsNone(run.grasps)
        try:
            import pandas  # noqa: F401
        except ImportError:
            with self.assertRaisesRegex(ImportError, "needs pandas"):
                run.objects_df()
        else:
            self.assertEqual(len(run.objects_df()), len(run.objects))
        with self.assertRaisesRegex(posebench.RunFolderError, "metrics.json: missing"):
            posebench.load_run(self.dir)

    def test_bad_estimates_are_recorded_with_the_sdks_reason_and_the_run_goes_on(self) -> None:
        run = posebench.run(SMOKE, NaNModel(), out=self.dir / "nan", progress=False, echo=False)
        self.assertEqual(run.exit_code, 0, "failed predictions are results, not run failures")
        reasons = [o["failure"] for o in run.failures]
        # What the segmenter missed never reached the model (the smoke kitchen's door, at times).
        from_model = [r for r in reasons if r != "not segmented"]
        self.assertTrue(from_model and all("is not finite" in r for r in from_model), reasons[:3])
        self.assertLess(len(reasons), len(run.objects))

    def test_a_class_defined_in_the_users_script_runs_over_exec(self) -> None:
        script = self.dir / "user_script.py"
        script.write_text(
            "import posebench, sys\n"
            "sys.path.insert(0, %r)\n"
            "from posebench_client import fit_box\n"
            "class Mine(posebench.Predictor):\n"
            "    def predict(self, frame):\n"
            "        out = []\n"
            "        for o in frame.objects:\n"
            "            pts = frame.points_m(o.mask)\n"
            "            if len(pts) >= 30:\n"
            "                out.append(posebench.Estimate(o.instance_id, *fit_box(pts, frame.up_camera)))\n"
            "        return out\n"
            "if __name__ == '__main__':\n"
            "    run = posebench.run('smoke', Mine(), out=sys.argv[1], transport='exec', progress=False, echo=False)\n"
            "    print(run.summary['n_objects'], run.predictor)\n" % str(ROOT / "examples" / "python")
        )
        # From a folder outside the checkout: the suite is the one the wheel ships.
        p = subprocess.run(
            [sys.executable, str(script), str(self.dir / "script")], capture_output=True, text=True, timeout=600, cwd=self.dir
        )
        self.assertEqual(p.returncode, 0, p.stderr)
        n, name = p.stdout.split()
        self.assertEqual(int(n), self.by_hand.summary["n_objects"])
        self.assertEqual(name, "Mine")
        self.assertIn("posebench._child", (self.dir / "script" / "config.resolved.toml").read_text())

    def test_a_script_that_runs_at_top_level_is_stopped_in_the_child(self) -> None:
        script = self.dir / "unguarded.py"
        script.write_text(
            "import posebench, sys\n"
            "class Mine(posebench.Predictor):\n"
            "    def predict(self, frame):\n"
            "        return []\n"
            "run = posebench.run('smoke', Mine(), out=sys.argv[1], transport='exec', progress=False, echo=False)\n"
            "print(len(run.failures), len(run.objects))\n"
        )
        p = subprocess.run(
            [sys.executable, str(script), str(self.dir / "unguarded")], capture_output=True, text=True, timeout=600, cwd=self.dir
        )
        self.assertEqual(p.returncode, 0, p.stderr)
        failed, total = map(int, p.stdout.split())
        self.assertEqual(failed, total, "the child never served: every object failed")
        log = (self.dir / "unguarded" / "predictor_io" / "predictor.stderr.log").read_text()
        self.assertIn('put the call under `if __name__ == "__main__":`', log)

    def test_the_shipped_suites_are_in_the_installed_package(self) -> None:
        shipped = posebench.suites()
        self.assertIn("smoke", shipped)
        self.assertTrue(str(shipped["smoke"]).startswith(str(Path(posebench.__file__).parent)))
        with self.assertRaisesRegex(posebench.RunError, "not a shipped suite"):
            posebench.suite_path("no-such-suite")

    def test_a_sequence_runs_in_tracking_mode_and_held_estimates_do_not_jitter(self) -> None:
        model = HoldFirst()
        run = posebench.run(
            ROOT / "suites" / "sequence-smoke.toml", model, out=self.dir / "sequence", transport="tcp", progress=False, echo=False
        )
        self.assertEqual(run.exit_code, 0)
        # Every scene's frames, in order, each sequence from frame 0.
        by_seq: Dict[str, List[int]] = {}
        for sid, k in model.seen:
            by_seq.setdefault(sid, []).append(k)
        self.assertEqual(len(by_seq), 3)
        for frames in by_seq.values():
            self.assertEqual(frames, sorted(frames))
            self.assertEqual(frames[0], 0)
        metrics = json.loads((self.dir / "sequence" / "metrics.json").read_text())
        st = metrics["stability"]["summary"]
        self.assertGreater(st["n_pairs"], 50)
        # Held in the world frame: no jitter at all (float rounding aside), whatever the accuracy.
        self.assertLess(st["rot_jitter_rms_deg"], 1e-4)
        self.assertLess(st["trans_jitter_rms_mm"], 1e-6)
        self.assertEqual(st["flip_rate_pct"], 0.0)
        self.assertIn("rot_jitter_rms_deg", st["intervals_95"])
        # The same through the run object.
        self.assertEqual(run.stability_summary, st)
        assert run.stability is not None
        self.assertEqual(len(run.stability), st["n_objects"])
        self.assertTrue(all(r["pairs"] >= 1 for r in run.stability))
        self.assertIsNone(self.by_hand.stability)
        self.assertIsNone(self.by_hand.stability_summary)

    def test_a_bad_suite_raises_with_the_binarys_message(self) -> None:
        bad = self.dir / "bad.toml"
        bad.write_text("name = 3\n")
        with self.assertRaisesRegex(posebench.RunError, "status 2"):
            posebench.run(bad, "geometric", out=self.dir / "bad", progress=False, echo=False)


if __name__ == "__main__":
    unittest.main()
