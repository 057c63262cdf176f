#!/usr/bin/env python3
"""Reference client of the posebench process protocol (docs/protocol.md), using only numpy.

Run by posebench as `--predictor "exec:python3 examples/python/posebench_client.py"`, or as a
long-lived server with `python3 examples/python/posebench_client.py --tcp PORT` and
`--predictor tcp:127.0.0.1:PORT` (port 0 picks a free port and prints it on the first line). It implements a
simple depth-based baseline: back-project the masked depth, trim outliers, and fit a box whose up
axis is the world up direction (from world_from_camera) and whose other axes come from a 2D PCA of the
points on the ground plane. Replace `estimate` with your model; keep the message handling.
"""

import json
import struct
import sys
import zlib

import numpy as np

PROTOCOL = 1


def read_png_gray8(path):
    """Minimal PNG reader for 8-bit greyscale, non-interlaced images (what posebench writes for masks)."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    pos, idat, width, height = 8, b"", 0, 0
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            width, height, depth, color = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and color == 0, f"{path}: expected 8-bit greyscale"
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = zlib.decompress(idat)
    img = np.zeros((height, width), dtype=np.uint8)
    prev = np.zeros(width, dtype=np.int32)
    stride = width + 1
    for y in range(height):
        f = raw[y * stride]
        line = np.frombuffer(raw[y * stride + 1 : (y + 1) * stride], dtype=np.uint8).astype(np.int32)
        if f == 0:
            cur = line
        elif f == 2:
            cur = (line + prev) & 0xFF
        else:  # sub (1), average (3), paeth (4): per-pixel
            cur = np.zeros(width, dtype=np.int32)
            for x in range(width):
                a = cur[x - 1] if x > 0 else 0
                b = prev[x]
                c = prev[x - 1] if x > 0 else 0
                if f == 1:
                    pred = a
                elif f == 3:
                    pred = (a + b) // 2
                else:
                    p = a + b - c
                    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[x] = (line[x] + pred) & 0xFF
        img[y] = cur
        prev = cur
    return img


def estimate(depth, mask, k, world_from_camera):
    """A box from masked depth: returns (R 3x3 camera_from_object, t (3,), size (3,), score)."""
    v, u = np.nonzero(mask & (depth > 0))
    if len(u) < 30:
        raise ValueError(f"{len(u)} valid depth points under the mask")
    z = depth[v, u].astype(np.float64)
    x = (u - k["cx"]) / k["fx"] * z
    y = (v - k["cy"]) / k["fy"] * z
    pts = np.stack([x, y, z], axis=1)
    med = np.median(pts, axis=0)
    d = np.linalg.norm(pts - med, axis=1)
    mad = np.median(np.abs(d - np.median(d)))
    pts = pts[d <= np.median(d) + 3 * 1.4826 * mad + 0.01]
    r_wc = np.array(world_from_camera["R"], dtype=np.float64)
    up_cam = r_wc.T @ np.array([0.0, 0.0, 1.0])  # world up, in the camera frame
    # Ground-plane basis and a 2D PCA for the horizontal axes.
    helper = np.array([1.0, 0.0, 0.0]) if abs(up_cam[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(up_cam, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up_cam, e1)
    flat = np.stack([pts @ e1, pts @ e2], axis=1)
    cov = np.cov((flat - flat.mean(axis=0)).T)
    w, vecs = np.linalg.eigh(cov)
    major = vecs[:, np.argmax(w)]
    x_axis = major[0] * e1 + major[1] * e2
    y_axis = up_cam
    z_axis = np.cross(x_axis, y_axis)
    if z_axis @ (-pts.mean(axis=0)) < 0:  # front (+z) towards the camera
        x_axis, z_axis = -x_axis, -z_axis
    rot = np.stack([x_axis, y_axis, z_axis], axis=1)
    local = (pts - pts.mean(axis=0)) @ rot
    lo, hi = local.min(axis=0), local.max(axis=0)
    center = pts.mean(axis=0) + rot @ ((lo + hi) / 2)
    size = np.maximum(hi - lo, 0.005)
    return rot, center, size, float(min(1.0, len(pts) / 400.0))


def handle(msg):
    if msg["type"] == "hello":
        return {"type": "hello", "protocol": PROTOCOL, "name": "numpy-reference-client"}
    if msg["type"] != "predict":
        return None
    depth = np.load(msg["depth_npy"])
    k = msg["intrinsics"]
    objects = []
    for obj in msg["objects"]:
        mask = read_png_gray8(obj["mask_png"]) > 127
        try:
            rot, t, size, score = estimate(depth, mask, k, msg["world_from_camera"])
        except ValueError as e:
            print(f"instance {obj['instance_id']}: {e}", file=sys.stderr)
            continue  # no entry: posebench records it as a failed prediction
        objects.append(
            {
                "instance_id": obj["instance_id"],
                "R": rot.tolist(),
                "t_m": t.tolist(),
                "size_m": size.tolist(),
                "score": score,
            }
        )
    return {"type": "prediction", "id": msg["id"], "objects": objects}


def serve_tcp(port):
    """Length-prefixed JSON messages (4-byte big-endian length, then UTF-8 JSON), one client at a time."""
    import socket

    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind(("127.0.0.1", port))
    server.listen(1)
    print(server.getsockname()[1], flush=True)

    def read_exact(conn, n):
        buf = b""
        while len(buf) < n:
            chunk = conn.recv(n - len(buf))
            if not chunk:
                return None
            buf += chunk
        return buf

    while True:
        conn, _ = server.accept()
        with conn:
            while True:
                head = read_exact(conn, 4)
                if head is None:
                    break
                body = read_exact(conn, struct.unpack(">I", head)[0])
                msg = json.loads(body)
                if msg.get("type") == "bye":
                    break
                reply = handle(msg)
                if reply is not None:
                    data = json.dumps(reply).encode()
                    conn.sendall(struct.pack(">I", len(data)) + data)


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--tcp":
        serve_tcp(int(sys.argv[2]))
        return
    for line in sys.stdin:
        msg = json.loads(line)
        if msg.get("type") == "bye":
            break
        reply = handle(msg)
        if reply is not None:
            sys.stdout.write(json.dumps(reply) + "\n")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
