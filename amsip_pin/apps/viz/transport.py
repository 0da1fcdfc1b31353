"""Where the drawing commands go: meshcat ``ViewerWindow`` look-alikes.

- `_ZmqWindow`: to a running MeshCat server, with a time-out on every ZMQ request (meshcat
  0.3.2's own window blocks forever, e.g. on ``capture_image`` with no browser connected,
  so `LiveView.get_image` could never return), and a batch mode (many commands, one request);
- `_RecordingWindow`: into a scene tree, for the static HTML export (no server);
- `_Raw`: a ready-lowered command.
"""

from __future__ import annotations

import contextlib
import threading
import warnings

from ...exceptions import ViewerError

#: Time-out [s] of one ZMQ request to the MeshCat server.
ZMQ_TIMEOUT_S = 10.0


def _import_meshcat():
    """Import meshcat without its DeprecationWarning (its visualizer imports the server module,
    which installs pyzmq's deprecated tornado ioloop)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.geometry  # noqa: F401
    return meshcat


# ===== windows: where the commands go ============================================================


class _ZmqWindow:
    """A meshcat ``ViewerWindow`` look-alike with time-outs on every request (thread-safe).

    meshcat 0.3.2's REQ socket blocks forever when the server does not answer (e.g.
    ``capture_image`` with no browser); here a time-out raises `ViewerError` and the socket is
    rebuilt, so the caller can go on.
    """

    def __init__(self, zmq_url: str, web_url: str, timeout_s: float = ZMQ_TIMEOUT_S):
        import zmq

        self._zmq = zmq
        self.zmq_url, self.web_url, self.timeout_s = zmq_url, web_url, timeout_s
        self.context: zmq.Context = zmq.Context.instance()
        self.lock = threading.RLock()
        self.server_proc = None
        self._batch, self._batch_owner = None, None
        self._connect()

    def _connect(self):
        zmq = self._zmq
        self.zmq_socket = self.context.socket(zmq.REQ)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, int(self.timeout_s * 1000))
        self.zmq_socket.setsockopt(zmq.SNDTIMEO, int(self.timeout_s * 1000))
        self.zmq_socket.connect(self.zmq_url)

    def _request(self, frames: list[bytes], timeout_s: float | None = None) -> bytes:
        zmq = self._zmq
        with self.lock:
            try:
                if timeout_s is not None:
                    self.zmq_socket.setsockopt(zmq.RCVTIMEO, int(timeout_s * 1000))
                self.zmq_socket.send_multipart(frames)
                return self.zmq_socket.recv()
            except zmq.Again as exc:
                self.zmq_socket.close(linger=0)
                self._connect()
                raise ViewerError(
                    f"the MeshCat server at {self.zmq_url} did not answer "
                    f"{frames[0].decode()!r} within "
                    f"{timeout_s or self.timeout_s:.1f} s"
                ) from exc
            finally:
                if timeout_s is not None and not self.zmq_socket.closed:
                    self.zmq_socket.setsockopt(zmq.RCVTIMEO, int(self.timeout_s * 1000))

    def send(self, command) -> None:
        import umsgpack

        data = command.lower()
        frames = [data["type"].encode(), data["path"].encode(), umsgpack.packb(data)]
        if self._batch is not None and threading.get_ident() == self._batch_owner:
            self._batch.extend(frames)
        else:
            self._request(frames)

    @contextlib.contextmanager
    def batch(self):
        """Send the commands issued in the block as one request (one ZMQ round trip)."""
        with self.lock:
            if self._batch is not None:  # nested: the outer block sends
                yield
                return
            self._batch, self._batch_owner = [], threading.get_ident()
            try:
                yield
                frames = self._batch
            finally:
                self._batch, self._batch_owner = None, None
            if frames:
                self._request([b"batch", *frames])

    def n_browsers(self) -> int:
        """Number of browsers connected to the server."""
        return int(self._request([b"n_browsers"]))

    def get_image(self, timeout_s: float = 10.0):
        """The browser's current rendering as a PIL image; `ViewerError` after `timeout_s`."""
        import io

        import umsgpack
        from meshcat.commands import CaptureImage
        from PIL import Image

        data = CaptureImage().lower()
        reply = self._request([b"capture_image", b"", umsgpack.packb(data)], timeout_s)
        if reply.startswith(b"error"):
            raise ViewerError(f"cannot capture an image: {reply.decode()}")
        return Image.open(io.BytesIO(reply))

    def close(self):
        with self.lock:
            if not self.zmq_socket.closed:
                self.zmq_socket.close(linger=0)


class _RecordingWindow:
    """Collects the commands a browser would get on connecting (the server's scene tree)."""

    def __init__(self):
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.web_url = None
        self.lock = threading.RLock()

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import find_node

        data = command.lower()
        packed = umsgpack.packb(data)
        path = [p for p in data["path"].split("/") if p]
        node = find_node(self.tree, path)
        kind = data["type"]
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        elif kind == "delete":
            raise ViewerError("delete is not supported by the static HTML recorder")

    @contextlib.contextmanager
    def batch(self):
        yield

    def commands(self) -> list[bytes]:
        from meshcat.servers.tree import walk

        out, animations = [], []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                animations.append(node.animation)
        return out + animations  # animations last: their targets must exist

    def close(self):
        pass


class _Raw:
    """A ready-lowered meshcat command."""

    def __init__(self, data: dict):
        self.data = data

    def lower(self) -> dict:
        return self.data
