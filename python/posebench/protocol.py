"""The process protocol (docs/protocol.md) from the predictor's side: a `Predictor` base class and
`serve()`, which answers posebench over stdin/stdout (`exec:`) or TCP (`tcp:`).
"""

from __future__ import annotations

import json
import numbers
import socket
import struct
import sys
import traceback
from typing import Any, BinaryIO, Callable, Dict, Iterable, List, Optional, TextIO, Union

from .estimate import Estimate, EstimateError
from .frame import Frame, FrameError

#: The protocol version this SDK speaks; posebench sends its own in `hello`, and both must agree.
PROTOCOL = 1
#: The largest message accepted over TCP (the harness's own limit).
MAX_MESSAGE_BYTES = 64 << 20


class ProtocolError(RuntimeError):
    """The other side spoke a different protocol version or sent something that is not a message."""


class Predictor:
    """Subclass and implement `predict`; then `serve(MyPredictor())` or `posebench.run(...)`.

    `predict(frame)` returns one `Estimate` per object of `frame.objects` it can estimate; an
    object left out is recorded as a failed prediction (say why with
    `frame.decline(instance_id, reason)`). An exception
    fails the whole frame (its message is recorded for every object; the traceback goes to stderr,
    which posebench keeps in `RUN/predictor_io/predictor.stderr.log`). The predictor may keep
    state between frames; frames arrive in suite order.
    """

    #: The name sent in `hello` (default: the class name).
    name: Optional[str] = None

    def predict(self, frame: Frame) -> Iterable[Estimate]:
        """Estimates for the objects of one frame."""
        raise NotImplementedError(f"{type(self).__name__}.predict is not implemented")

    def close(self) -> None:
        """Called once when posebench says `bye` or the connection ends."""


class Session:
    """Turns requests into replies for one predictor (transport-independent)."""

    def __init__(self, predictor: Predictor, log: TextIO) -> None:
        self.predictor = predictor
        self.log = log
        self.frames = 0
        #: Set when the session must end after its reply is sent (a protocol version mismatch).
        self.fatal: Optional[ProtocolError] = None

    def handle(self, msg: Any) -> Optional[Dict[str, Any]]:
        """The reply to one message (`None` for none); raises ProtocolError on a version mismatch."""
        if not isinstance(msg, dict) or "type" not in msg:
            raise ProtocolError(f"not a protocol message: {str(msg)[:160]}")
        kind = msg["type"]
        if kind == "hello":
            theirs = msg.get("protocol")
            if theirs != PROTOCOL:
                self.fatal = ProtocolError(
                    f"posebench speaks protocol {theirs!r}, this SDK protocol {PROTOCOL}: "
                    "install the posebench wheel that matches the binary"
                )
                return {"type": "error", "message": str(self.fatal)}
            name = self.predictor.name or type(self.predictor).__name__
            return {"type": "hello", "protocol": PROTOCOL, "name": name}
        if kind == "predict":
            return self._predict(msg)
        if kind == "bye":
            return None
        print(f"posebench SDK: ignoring a message of type {kind!r}", file=self.log)
        return None

    def _predict(self, msg: Dict[str, Any]) -> Dict[str, Any]:
        request_id = msg.get("id")
        try:
            frame = Frame.from_message(msg)
        except FrameError as e:
            return {"type": "error", "id": request_id, "message": f"bad predict message: {e}"}
        self.frames += 1
        try:
            estimates = list(self.predictor.predict(frame) or [])
        except Exception as e:  # noqa: BLE001 - the user's model may raise anything; the run goes on
            traceback.print_exc(file=self.log)
            self.log.flush()
            return {"type": "error", "id": request_id, "message": f"{type(e).__name__}: {e}"[:500]}
        asked = {o.instance_id for o in frame.objects}
        objects: List[Dict[str, Any]] = []
        failures: List[Dict[str, Any]] = []
        seen = set()
        for est in estimates:
            if not isinstance(est, Estimate):
                failures_msg = f"predict returned a {type(est).__name__}, not an Estimate: {str(est)[:80]}"
                print(f"posebench SDK: frame {request_id}: {failures_msg}", file=self.log)
                return {"type": "error", "id": request_id, "message": failures_msg}
            try:
                entry = est.to_message(asked)
            except EstimateError as err:
                print(f"posebench SDK: frame {request_id}: {err}", file=self.log)
                if isinstance(est.instance_id, numbers.Integral) and int(est.instance_id) in asked:
                    failures.append({"instance_id": int(est.instance_id), "message": f"invalid estimate: {err}"})
                    seen.add(int(est.instance_id))
                continue
            if entry["instance_id"] in seen:
                print(f"posebench SDK: frame {request_id}: a second estimate for instance {entry['instance_id']} ignored", file=self.log)
                continue
            seen.add(entry["instance_id"])
            objects.append(entry)
        for iid, reason in frame.declined:
            if iid in asked and iid not in seen:
                failures.append({"instance_id": iid, "message": reason})
                seen.add(iid)
        reply: Dict[str, Any] = {"type": "prediction", "id": request_id, "objects": objects}
        if failures:
            reply["failures"] = failures
        return reply


def _dump(reply: Dict[str, Any]) -> str:
    # allow_nan=False: NaN is not JSON; the estimate checks keep it out, this makes sure.
    return json.dumps(reply, allow_nan=False)


def serve_stdio(predictor: Predictor, stdin: Optional[TextIO] = None, stdout: Optional[TextIO] = None, log: Optional[TextIO] = None) -> None:
    """JSON Lines over stdin/stdout: what `--predictor "exec:python3 my_model.py"` runs."""
    stdin = stdin or sys.stdin
    stdout = stdout or sys.stdout
    log = log or sys.stderr
    # Anything the model prints would corrupt the reply stream: send print() to stderr meanwhile.
    real_stdout = sys.stdout
    sys.stdout = log
    session = Session(predictor, log)
    try:
        for line in stdin:
            if not line.strip():
                continue
            try:
                msg = json.loads(line)
            except json.JSONDecodeError as e:
                raise ProtocolError(f"a request line that is not JSON ({e}): {line[:160]!r}") from e
            if isinstance(msg, dict) and msg.get("type") == "bye":
                break
            reply = session.handle(msg)
            if reply is not None:
                stdout.write(_dump(reply) + "\n")
                stdout.flush()
            if session.fatal is not None:
                raise session.fatal
    finally:
        sys.stdout = real_stdout
        predictor.close()


def _read_exact(conn: Union[socket.socket, BinaryIO], n: int) -> Optional[bytes]:
    buf = b""
    while len(buf) < n:
        chunk = conn.recv(n - len(buf)) if isinstance(conn, socket.socket) else conn.read(n - len(buf))
        if not chunk:
            return None
        buf += chunk
    return buf


class TcpServer:
    """Length-prefixed JSON over TCP (4-byte big-endian length, then UTF-8 JSON), one connection at a
    time, each a new session of the same predictor. `port=0` picks a free port (`.port`)."""

    def __init__(self, predictor: Predictor, host: str = "127.0.0.1", port: int = 0, log: Optional[TextIO] = None) -> None:
        self.predictor = predictor
        self.log = log or sys.stderr
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((host, port))
        self.sock.listen(1)
        self.port: int = self.sock.getsockname()[1]
        self._closed = False

    def serve_forever(self, on_connection_end: Optional[Callable[[], bool]] = None) -> None:
        """Serves connections until `close()` (or until `on_connection_end` returns True)."""
        try:
            while not self._closed:
                try:
                    conn, _ = self.sock.accept()
                except OSError:
                    break
                with conn:
                    self._serve_connection(conn)
                if on_connection_end is not None and on_connection_end():
                    break
        finally:
            self.predictor.close()

    def _serve_connection(self, conn: socket.socket) -> None:
        session = Session(self.predictor, self.log)
        while True:
            head = _read_exact(conn, 4)
            if head is None:
                return
            (n,) = struct.unpack(">I", head)
            if n > MAX_MESSAGE_BYTES:
                raise ProtocolError(f"a message of {n} bytes (limit {MAX_MESSAGE_BYTES})")
            body = _read_exact(conn, n)
            if body is None:
                return
            msg = json.loads(body)
            if isinstance(msg, dict) and msg.get("type") == "bye":
                return
            reply = session.handle(msg)
            if reply is not None:
                data = _dump(reply).encode()
                conn.sendall(struct.pack(">I", len(data)) + data)
            if session.fatal is not None:
                raise session.fatal

    def close(self) -> None:
        """Stops accepting connections."""
        self._closed = True
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()


def serve(predictor: Predictor, tcp: Optional[int] = None, host: str = "127.0.0.1") -> None:
    """Answers posebench: over stdin/stdout by default (run with `--predictor "exec:python3 FILE"`),
    or as a TCP server on `tcp` (0: a free port; the port is printed on stdout's first line; run
    with `--predictor tcp:HOST:PORT`). A protocol version mismatch ends with exit status 2."""
    if not isinstance(predictor, Predictor):
        raise TypeError(f"serve() needs a posebench.Predictor, got {type(predictor).__name__}")
    try:
        if tcp is None:
            serve_stdio(predictor)
        else:
            server = TcpServer(predictor, host, tcp)
            print(server.port, flush=True)
            server.serve_forever()
    except ProtocolError as e:
        print(f"posebench SDK: {e}", file=sys.stderr)
        raise SystemExit(2) from e
