"""A MeshCat server that is safe to start from a command: local only, drained, always killed.

meshcat 0.3.2's own server and launcher have pitfalls this module works around:

- its web server listens on all interfaces; ours binds 127.0.0.1 only (web and ZMQ), on
  free ports chosen by the OS (no port scanning, no races);
- ``meshcat.Visualizer()`` reads only two lines of the server's output pipe, so after many
  browser reconnects the server blocks on a full pipe; ours writes its output to a log file;
- ``capture_image`` with no browser connected waits forever and blocks the ZMQ socket; ours
  answers with an error after a time-out;
- the server must not outlive the command: `MeshcatServer` kills it on ``close()``, on exit
  of the ``with`` block, at interpreter exit, on SIGTERM and Ctrl-C, and the server itself
  exits when its parent process disappears.

Run as ``python -m amsip_pin.apps.viz.server [--parent-pid PID]``; it prints
``zmq_url=...`` and ``web_url=...`` on two lines, then serves. (`MeshcatServer` starts it
with ``python -c "from amsip_pin.apps.viz.server import main; main()" ...``: the same `main`,
without runpy's warning that ``amsip_pin.apps.viz`` imported this module before running it.)
"""

from __future__ import annotations

import atexit
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from ...exceptions import ViewerError

#: Time [s] the server answers a ``capture_image`` within, when no browser is connected.
CAPTURE_TIMEOUT_S = 5.0
#: Time [s] allowed for the server subprocess to print its URLs.
START_TIMEOUT_S = 30.0

_LIVE_SERVERS: set[MeshcatServer] = set()
_LIVE_LOCK = threading.Lock()


class MeshcatServer:
    """A meshcat-server subprocess bound to 127.0.0.1 on free ports (a context manager).

    Attributes:
        web_url: The page to open in a browser, ``http://127.0.0.1:PORT/static/``.
        zmq_url: The ZMQ endpoint of the server, ``tcp://127.0.0.1:PORT``.
        log_path: The file that receives the server's stdout and stderr.
        pid: The server's process id.

    The server is killed by `close()`, at exit of the ``with`` block, at interpreter exit
    (atexit), and on SIGTERM (converted to ``SystemExit`` while a server runs, when the
    handler was the default). It also exits by itself when this process disappears.
    """

    def __init__(
        self,
        start_timeout_s: float = START_TIMEOUT_S,
        log_path: str | os.PathLike[str] | None = None,
        capture_timeout_s: float = CAPTURE_TIMEOUT_S,
    ) -> None:
        self._tmpdir = None
        if log_path is None:
            self._tmpdir = tempfile.mkdtemp(prefix="amsip-meshcat-")
            log_path = Path(self._tmpdir) / "meshcat-server.log"
        self.log_path = Path(log_path)
        self._log = open(self.log_path, "wb")  # noqa: SIM115 (closed in close())
        env = dict(os.environ)
        pkg_root = str(Path(__file__).resolve().parents[3])
        env["PYTHONPATH"] = pkg_root + os.pathsep + env.get("PYTHONPATH", "")
        env["PYTHONUNBUFFERED"] = "1"
        # own session: a Ctrl-C in the terminal reaches us, and we end the server ourselves
        self._proc = subprocess.Popen(
            [
                sys.executable,
                "-u",
                "-c",
                "from amsip_pin.apps.viz.server import main; main()",
                "--parent-pid",
                str(os.getpid()),
                "--capture-timeout",
                str(capture_timeout_s),
            ]
            + (["--cleanup-dir", self._tmpdir] if self._tmpdir else []),
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )
        self.pid = self._proc.pid
        with _LIVE_LOCK:
            _LIVE_SERVERS.add(self)
        _install_handlers()
        try:
            self.zmq_url, self.web_url = self._read_urls(start_timeout_s)
        except BaseException:
            self.close()
            raise

    def _read_urls(self, timeout_s: float) -> tuple[str, str]:
        deadline = time.monotonic() + timeout_s
        while True:
            text = self.log_path.read_text(errors="replace")
            zmq = re.search(r"^zmq_url=(\S+)$", text, re.M)
            web = re.search(r"^web_url=(\S+)$", text, re.M)
            if zmq and web:
                return zmq.group(1), web.group(1)
            if self._proc.poll() is not None:
                raise ViewerError(
                    f"the MeshCat server exited with code {self._proc.returncode}"
                    f" before it was ready; its output:\n{text[-2000:]}"
                )
            if time.monotonic() > deadline:
                raise ViewerError(
                    f"the MeshCat server did not start within {timeout_s:.0f} s;"
                    f" its output:\n{text[-2000:]}"
                )
            time.sleep(0.02)

    @property
    def web_port(self) -> int:
        port = re.search(r":(\d+)/", self.web_url)
        assert port is not None, self.web_url  # web_url is always http://127.0.0.1:PORT/static/
        return int(port.group(1))

    @property
    def alive(self) -> bool:
        return self._proc.poll() is None

    def log_text(self) -> str:
        """The server's output so far."""
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def close(self) -> None:
        """Kill the server (idempotent) and remove its log folder."""
        proc = getattr(self, "_proc", None)
        if proc is not None and proc.poll() is None:
            try:
                proc.terminate()
                proc.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5.0)
            except ProcessLookupError:
                pass
        with _LIVE_LOCK:
            _LIVE_SERVERS.discard(self)
        log = getattr(self, "_log", None)
        if log is not None and not log.closed:
            log.close()
        if self._tmpdir is not None:
            import shutil

            shutil.rmtree(self._tmpdir, ignore_errors=True)
            self._tmpdir = None

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: best effort
            pass

    def __repr__(self) -> str:
        state = "running" if self.alive else "stopped"
        return f"<MeshcatServer {state} pid={self.pid} web_url={self.web_url!r}>"


# ----- process-wide clean-up -------------------------------------------------------------------

_HANDLERS_INSTALLED = False


def close_all_servers() -> None:
    """Kill every `MeshcatServer` of this process (registered with atexit)."""
    with _LIVE_LOCK:
        servers = list(_LIVE_SERVERS)
    for srv in servers:
        srv.close()


def _on_sigterm(signum, frame):
    close_all_servers()
    raise SystemExit(128 + signum)


def _install_handlers() -> None:
    """atexit clean-up always; a SIGTERM handler if SIGTERM still has its default action."""
    global _HANDLERS_INSTALLED
    if _HANDLERS_INSTALLED:
        return
    _HANDLERS_INSTALLED = True
    atexit.register(close_all_servers)
    if threading.current_thread() is threading.main_thread():
        try:
            if signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, None):
                signal.signal(signal.SIGTERM, _on_sigterm)
        except (ValueError, OSError):  # not the main thread of the main interpreter
            pass


# ----- the server process ------------------------------------------------------------------------


def _serve(
    parent_pid: int | None,
    capture_timeout_s: float = CAPTURE_TIMEOUT_S,
    cleanup_dir: str | None = None,
) -> None:
    """Serve until SIGTERM, Ctrl-C or (with `parent_pid`) the parent's exit, after printing
    the two URL lines; an orphaned server removes `cleanup_dir` (its log folder)."""
    import tornado.ioloop

    from .bridge import LocalBridge

    bridge = LocalBridge(capture_timeout_s)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)

    if parent_pid:

        def watchdog():
            if not _pid_alive(parent_pid) or os.getppid() != parent_pid:
                if cleanup_dir:  # orphaned (the parent was killed): remove our log folder
                    import shutil

                    shutil.rmtree(cleanup_dir, ignore_errors=True)
                bridge.ioloop.stop()

        tornado.ioloop.PeriodicCallback(watchdog, 500).start()

    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def main(argv: Sequence[str] | None = None) -> None:
    import argparse

    parser = argparse.ArgumentParser(
        description="MeshCat server bound to 127.0.0.1 (used by amsip_pin.apps.viz)"
    )
    parser.add_argument(
        "--parent-pid", type=int, default=None, help="exit when this process is gone"
    )
    parser.add_argument(
        "--capture-timeout",
        type=float,
        default=CAPTURE_TIMEOUT_S,
        help="seconds a capture_image waits for a browser [s]",
    )
    parser.add_argument(
        "--cleanup-dir", default=None, help="folder to remove when the parent is gone"
    )
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *a: sys.exit(0))
    _serve(args.parent_pid, args.capture_timeout, args.cleanup_dir)


if __name__ == "__main__":
    main()
