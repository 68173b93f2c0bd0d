"""A client of ``dsdnet serve`` for a robot controller in another process (docs/serve.md).

    from dsdnet import Client
    client = Client("http://127.0.0.1:8080")
    client.info()["run"]["task"]            # 'cutting'
    answer = client.predict("scene.png", joining="stop")
    answer.positions                        # (T, D) array of commands, one per answer.dt
    answer.segments[0]["goal"]              # the first segment's DMP goal

Only the standard library and numpy; one keep-alive connection per thread, so a client can
be shared between threads. A refused request raises :class:`ServeError` with the server's
status and message.
"""

from __future__ import annotations

import base64
import http.client
import json
import os
import struct
import threading
import zlib
from typing import Any, Dict, List, Optional, Union
from urllib.parse import urlencode, urlsplit

import numpy as np

ImageLike = Union[bytes, str, "os.PathLike[str]", np.ndarray]


class ServeError(Exception):
    """A request the server refused or failed: ``status`` (HTTP) and ``message``."""

    def __init__(self, status: int, message: str):
        super().__init__(f"{status}: {message}")
        self.status = status
        self.message = message


class Answer:
    """A predicted motion from the server.

    ``count`` segments (their DMPs in ``segments``: ``y0``, ``goal``, ``tau``, ``w``);
    ``positions`` (and, when executed, ``velocities`` and ``accelerations``) as ``(T, D)``
    arrays, row ``k`` at time ``(k + 1) * dt``; ``boundaries``: the row at which each segment
    starts, plus ``T``; ``joining``: ``offline``, ``stop`` or ``smooth``; ``timing``: the
    server's milliseconds; ``raw``: the whole JSON answer.
    """

    def __init__(self, raw: Dict[str, Any]):
        self.raw = raw
        motion = raw["motion"]
        self.count: int = raw["count"]
        self.segments: List[Dict[str, Any]] = raw["segments"]
        self.joining: str = motion["joining"]
        self.dt: float = motion["dt"]
        self.dofs: List[str] = motion["dofs"]
        self.boundaries: List[int] = motion["boundaries"]
        self.timing: Dict[str, float] = raw["timing"]
        d = len(self.dofs)

        def rows(name: str) -> Optional[np.ndarray]:
            if name not in motion:
                return None
            return np.asarray(motion[name], dtype=np.float64).reshape(-1, d)

        self.positions = rows("position")
        self.velocities = rows("velocity")
        self.accelerations = rows("acceleration")

    def __repr__(self) -> str:
        return (f"Answer(count={self.count}, joining={self.joining!r}, "
                f"steps={self.raw['motion']['steps']}, dt={self.dt})")


def png_bytes(image: np.ndarray) -> bytes:
    """PNG bytes of a uint8 image: ``(H, W)`` grey, ``(C, H, W)`` with C 1 or 3 (the network
    input's layout), or ``(H, W, 3)``."""
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise ValueError(f"the image must be uint8, got {a.dtype}")
    if a.ndim == 3 and a.shape[0] in (1, 3) and a.shape[2] not in (1, 3):
        a = np.moveaxis(a, 0, -1)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim == 2:
        color = 0
    elif a.ndim == 3 and a.shape[2] == 3:
        color = 2
    else:
        raise ValueError(f"the image must be (H, W), (C, H, W) or (H, W, 3), got {a.shape}")
    h, w = a.shape[:2]
    raw = b"".join(b"\x00" + a[r].tobytes() for r in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", w, h, 8, color, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


class Client:
    """The server at ``url`` (``http://HOST:PORT``); ``timeout`` in seconds per request."""

    def __init__(self, url: str = "http://127.0.0.1:8080", timeout: float = 30.0):
        parts = urlsplit(url)
        if parts.scheme != "http" or not parts.hostname:
            raise ValueError(f"{url!r}: give the server as http://HOST:PORT")
        self.url = url
        self.host = parts.hostname
        self.port = parts.port or 80
        self.timeout = timeout
        self._local = threading.local()

    def _connection(self) -> http.client.HTTPConnection:
        conn = getattr(self._local, "conn", None)
        if conn is None:
            conn = http.client.HTTPConnection(self.host, self.port, timeout=self.timeout)
            self._local.conn = conn
        return conn

    def _request(self, method: str, path: str, body: Optional[bytes] = None,
                 content_type: Optional[str] = None) -> Dict[str, Any]:
        headers = {"Content-Type": content_type} if content_type else {}
        for attempt in (0, 1):
            conn = self._connection()
            try:
                conn.request(method, path, body=body, headers=headers)
                resp = conn.getresponse()
                data = resp.read()
                break
            except (ConnectionError, http.client.HTTPException):
                # A keep-alive connection the server closed: one new try on a fresh one.
                conn.close()
                self._local.conn = None
                if attempt == 1:
                    raise
        try:
            answer = json.loads(data)
        except ValueError:
            raise ServeError(resp.status, data.decode("utf-8", "replace")) from None
        if resp.status != 200:
            raise ServeError(resp.status, answer.get("error", str(answer)))
        return answer

    def health(self) -> Dict[str, Any]:
        """``GET /health``: ``{"status": "ok"}``."""
        return self._request("GET", "/health")

    def info(self) -> Dict[str, Any]:
        """``GET /info``: the run (task, model, preset, image shape, DoFs, dt), the version,
        the server's settings and counts."""
        return self._request("GET", "/info")

    def predict(self, image: ImageLike, *, joining: Optional[str] = None,
                switch_at: Union[None, float, str] = None,
                arrive_within: Optional[float] = None, via_within: Optional[float] = None,
                rate: Optional[float] = None, motion: bool = True) -> Answer:
        """The motion of ``image``: PNG or JPEG bytes, a path to one, or a uint8 array (see
        :func:`png_bytes`), at the run's input size. ``joining`` ``"stop"`` or ``"smooth"``
        executes the segments online (``switch_at``: a share in (0, 1] or ``"arrive"``,
        ``arrive_within``, ``via_within``, ``rate`` in Hz), as ``dsdnet predict --joining`` does; without it
        they are rolled out offline. ``motion=False`` leaves the rows out."""
        if isinstance(image, np.ndarray):
            body = png_bytes(image)
        elif isinstance(image, (bytes, bytearray)):
            body = bytes(image)
        else:
            with open(image, "rb") as f:
                body = f.read()
        options = {"joining": joining, "switch_at": switch_at, "arrive_within": arrive_within,
                   "via_within": via_within, "rate": rate, "motion": None if motion else "false"}
        query = urlencode({k: v for k, v in options.items() if v is not None})
        path = "/predict" + (f"?{query}" if query else "")
        return Answer(self._request("POST", path, body, "application/octet-stream"))

    def predict_json(self, image: bytes, **options: Any) -> Answer:
        """The same through a JSON body (``{"image": BASE64, ...options}``)."""
        payload = {"image": base64.b64encode(image).decode("ascii"), **options}
        body = json.dumps(payload).encode()
        return Answer(self._request("POST", "/predict", body, "application/json"))

    def dmps(self, answer: Answer) -> list:
        """The answer's segments as :class:`dsdnet.dmp.Dmp` objects (the run's gains and
        step from ``info()``), for a controller that runs :class:`dsdnet.dmp.Executor` itself:
        ``dmp.Executor(client.dmps(answer), joining="smooth")``."""
        from . import dmp

        info = getattr(self, "_dmp_config", None)
        if info is None:
            info = self._dmp_config = self.info()["run"]["dmp"]
        return [dmp.Dmp(s["y0"], s["goal"], s["w"], s["tau"], ay=info["ay"], dt=info["dt"],
                        by=info["by"], formulation=info["formulation"])
                for s in answer.segments]

    def close(self) -> None:
        """Closes this thread's connection."""
        conn = getattr(self._local, "conn", None)
        if conn is not None:
            conn.close()
            self._local.conn = None
