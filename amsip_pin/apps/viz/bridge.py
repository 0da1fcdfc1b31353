"""The server process's side of `server`: meshcat's ZMQ-to-WebSocket bridge, bound to
127.0.0.1 on free ports, with a time-out on ``capture_image`` and batched scene commands.

Imported only by the server subprocess (`server._serve`): it loads tornado and zmq.
"""

from __future__ import annotations

import time
from typing import Any

import tornado.httpserver
import tornado.netutil
import tornado.web
import zmq
from meshcat.servers import zmqserver

#: The only address the server listens on.
HOST = "127.0.0.1"


class LocalApplication(tornado.web.Application):
    """Listens on 127.0.0.1 only; port 0 means a free port chosen by the OS."""

    bound_port: int | None = None

    def listen(self, port: int, address: str = HOST, **kwargs: Any) -> Any:  # type: ignore[override]
        sockets = tornado.netutil.bind_sockets(port, address=HOST)
        server = tornado.httpserver.HTTPServer(self, **kwargs)
        server.add_sockets(sockets)
        self.bound_port = sockets[0].getsockname()[1]
        return server


class LocalBridge(zmqserver.ZMQWebSocketBridge):
    """meshcat's bridge on `LocalApplication`, on a free ZMQ port of 127.0.0.1.

    Beyond meshcat's commands: ``capture_image`` with no browser connected is retried for
    `capture_timeout_s` [s], then answered with an error; ``n_browsers`` answers the number
    of connected browsers; ``batch`` applies many (type, path, data) commands with one reply.
    """

    tree: Any  # meshcat's scene tree (set by the base class)

    def __init__(self, capture_timeout_s: float) -> None:
        self.capture_timeout_s = capture_timeout_s
        self._capture_deadline: float | None = None
        super().__init__(zmq_url=f"tcp://{HOST}:*", host=HOST, port=0)
        self.fileserver_port = self.app.bound_port
        self.web_url = f"http://{HOST}:{self.fileserver_port}/static/"

    def make_app(self) -> LocalApplication:
        return LocalApplication(
            [
                (
                    r"/static/(.*)",
                    zmqserver.StaticFileHandlerNoCache,
                    {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML},
                ),
                (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
            ]
        )

    def setup_zmq(self, url: str) -> tuple[Any, Any, str]:
        sock, stream, _ = super().setup_zmq(url)
        return sock, stream, sock.getsockopt(zmq.LAST_ENDPOINT).decode()

    def handle_zmq(self, frames: list[bytes]) -> None:
        if frames[0] == b"capture_image" and not self.websocket_pool:
            self._capture_deadline = self._capture_deadline or (
                time.monotonic() + self.capture_timeout_s
            )
            if time.monotonic() > self._capture_deadline:
                self._capture_deadline = None
                # through the stream: a direct send from a timer leaves the stream's
                # edge-triggered poller unaware of requests queued meanwhile
                self.zmq_stream.send(b"error: no browser connected")
                return
            self.ioloop.call_later(0.2, lambda: self.handle_zmq(frames))
            return
        if frames[0] == b"capture_image":
            self._capture_deadline = None
        elif frames[0] == b"n_browsers":
            self.zmq_socket.send(str(len(self.websocket_pool)).encode())
            return
        elif frames[0] == b"batch":
            self.handle_batch(frames[1:])
            return
        super().handle_zmq(frames)

    def handle_batch(self, frames: list[bytes]) -> None:
        """Many scene commands in one request: (type, path, data) triples, one reply."""
        if len(frames) % 3:
            self.zmq_socket.send(b"error: a batch needs (type, path, data) triples")
            return
        # reply first: the client does not wait for the forwarding to the browsers
        self.zmq_socket.send(b"ok")
        for i in range(0, len(frames), 3):
            cmd = frames[i].decode("utf-8")
            if cmd not in zmqserver.MESHCAT_COMMANDS:
                continue
            path = [p for p in frames[i + 1].decode("utf-8").split("/") if p]
            self.apply(cmd, path, frames[i : i + 3])

    def apply(self, cmd: str, path: list[str], triple: list[bytes]) -> None:
        """The scene-tree update and forwarding of meshcat's handle_zmq, without reply."""
        node = zmqserver.find_node(self.tree, path)
        data = triple[2]
        if not (cmd == "set_object" and node.object and node.object == data):
            self.forward_to_websockets(triple)
        if cmd == "set_transform":
            node.transform = data
        elif cmd == "set_object":
            node.object, node.properties = data, []
        elif cmd == "set_property":
            node.properties.append(data)
        elif cmd == "set_animation":
            node.animation = data
        elif cmd == "delete":
            if path:
                parent = zmqserver.find_node(self.tree, path[:-1])
                if path[-1] in parent:
                    del parent[path[-1]]
            else:
                self.tree = zmqserver.SceneTree()
