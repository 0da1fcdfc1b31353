"""Fetching the problem sets into the cache (`amsip_pin.problems.fetch`), never from the
network: a fake sdist served by a fake index on the loopback interface (JSON and HTML
pages, PEP 691 / 503), a file:// index, or a local sdist file."""

from __future__ import annotations

import hashlib
import http.server
import io
import json
import tarfile
import threading
from pathlib import Path

import pytest

import amsip_pin as ap
from amsip_pin.problems import fetch

MBM = Path(__file__).resolve().parent / "data" / "mbm"


def _tar_bytes(members: dict[str, bytes], mode: str) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode=mode) as tar:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    return buf.getvalue()


def fake_sdist(extra: dict[str, bytes] | None = None) -> bytes:
    """An sdist shaped like vamp-planner's: the licence, resources/panda/ with the robot
    files and a problems.tar.bz2 of two problems, and files that are not kept."""
    problems = {
        f"problems/cage_panda/{kind}{k:04d}.yaml": (
            MBM / "problems" / "cage_panda" / f"{kind}{k:04d}.yaml"
        ).read_bytes()
        for kind in ("scene", "request")
        for k in (1, 2)
    }
    top = "vamp_planner-0.6.4/"
    members = {
        top + "LICENSE.txt": b"Apache License 2.0 (test)\n",
        top + "README.md": b"not kept\n",
        top + "resources/capt_demo.gif": b"not kept",
        top + "resources/panda/panda.urdf": (MBM / "panda.urdf").read_bytes(),
        top + "resources/panda/panda.srdf": (MBM / "panda.srdf").read_bytes(),
        top + "resources/panda/panda_spherized.urdf": b"not kept",
        top + "resources/panda/meshes/collision/link0.obj": b"v 0 0 0\n",
        top + "resources/panda/problems.tar.bz2": _tar_bytes(problems, "w:bz2"),
        top + "resources/ur5/ur5.urdf": b"another robot: not kept",
    }
    members.update(extra or {})
    return _tar_bytes(members, "w:gz")


def pinned(data: bytes) -> fetch.Sdist:
    return fetch.Sdist(
        project="vamp-planner",
        version="0.6.4",
        filename="vamp_planner-0.6.4.tar.gz",
        sha256=hashlib.sha256(data).hexdigest(),
        size=len(data),
    )


class Index:
    """A fake package index on 127.0.0.1: /simple/vamp-planner/ (JSON or HTML) and the file."""

    def __init__(self, data: bytes, kind: str = "json", listed_sha: str | None = None):
        self.data, self.kind, self.requests = data, kind, []
        sha = listed_sha or hashlib.sha256(data).hexdigest()
        index = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args):  # quiet
                pass

            def do_GET(self):
                index.requests.append((self.path, self.headers.get("Accept")))
                if self.path == "/simple/vamp-planner/":
                    if index.kind == "json":
                        body = json.dumps(
                            {
                                "meta": {"api-version": "1.1"},
                                "name": "vamp-planner",
                                "files": [
                                    {"filename": "vamp_planner-0.6.3.tar.gz", "url": "/x.tgz",
                                     "hashes": {}},
                                    {"filename": "vamp_planner-0.6.4.tar.gz",
                                     "url": "../../files/vamp_planner-0.6.4.tar.gz",
                                     "hashes": {"sha256": sha}},
                                ],
                            }
                        ).encode()  # fmt: skip
                        ctype = "application/vnd.pypi.simple.v1+json"
                    else:
                        body = (
                            '<html><body><a href="/files/other.tar.gz">other</a>'
                            f'<a href="../../files/vamp_planner-0.6.4.tar.gz#sha256={sha}">'
                            "vamp_planner-0.6.4.tar.gz</a></body></html>"
                        ).encode()
                        ctype = "text/html"
                elif self.path == "/files/vamp_planner-0.6.4.tar.gz":
                    body, ctype = index.data, "application/octet-stream"
                else:
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

        self.server = http.server.HTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_port}/simple"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()
        self.thread.join(timeout=10)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv(fetch.CACHE_ENV, str(folder))
    return folder


def _check_entry(entry: Path, sdist: fetch.Sdist):
    assert entry == fetch.cache_dir() / "vamp-planner-0.6.4" and fetch.is_complete(entry)
    files = sorted(str(p.relative_to(entry)) for p in entry.rglob("*") if p.is_file())
    assert files == [
        "LICENSE.txt",
        "SOURCE.json",
        "panda/meshes/collision/link0.obj",
        "panda/panda.srdf",
        "panda/panda.urdf",
        "panda/problems/cage_panda/request0001.yaml",
        "panda/problems/cage_panda/request0002.yaml",
        "panda/problems/cage_panda/scene0001.yaml",
        "panda/problems/cage_panda/scene0002.yaml",
    ]
    source = json.loads((entry / "SOURCE.json").read_text())
    assert source["sha256"] == sdist.sha256 and source["files"] == 8
    assert (entry / "panda/panda.urdf").read_bytes() == (MBM / "panda.urdf").read_bytes()
    assert [p.name for p in entry.parent.iterdir()] == ["vamp-planner-0.6.4"]  # no temp left


@pytest.mark.parametrize("kind", ["json", "html"])
def test_fetch_from_an_index(cache, kind):
    data = fake_sdist()
    sdist = pinned(data)
    with Index(data, kind) as index:
        lines: list[str] = []
        entry = fetch.ensure_data(sdist, index=index.url, progress=lines.append)
        assert [p for p, _ in index.requests] == [
            "/simple/vamp-planner/",
            "/files/vamp_planner-0.6.4.tar.gz",
        ]
        assert "application/vnd.pypi.simple.v1+json" in index.requests[0][1]  # PEP 691 first
        assert lines[0].startswith("downloading vamp_planner-0.6.4.tar.gz")
    _check_entry(entry, sdist)
    # a second call reads the cache: the index is gone, and fetching is off
    assert fetch.ensure_data(sdist, index="http://127.0.0.1:9/simple", fetch=False) == entry


def test_fetch_from_a_file_index(cache, tmp_path):
    data = fake_sdist()
    sdist = pinned(data)
    files = tmp_path / "index" / "files"
    files.mkdir(parents=True)
    (files / sdist.filename).write_bytes(data)
    page = tmp_path / "index" / "simple" / "vamp-planner"
    page.mkdir(parents=True)
    (page / "index.html").write_text(
        f'<a href="../../files/{sdist.filename}#sha256={sdist.sha256}">{sdist.filename}</a>'
    )
    entry = fetch.ensure_data(sdist, index=(tmp_path / "index" / "simple").as_uri())
    _check_entry(entry, sdist)


def test_a_corrupt_download_leaves_nothing(cache):
    data = fake_sdist()
    other = pinned(fake_sdist({"vamp_planner-0.6.4/NEW": b"changed"}))
    with Index(data, listed_sha=other.sha256) as index:  # the page agrees with the pin...
        with pytest.raises(ap.ProblemDataError, match="is not the pinned"):
            fetch.ensure_data(other, index=index.url)  # ...the file does not
    with Index(data) as index:  # the page's hash differs from the pin
        with pytest.raises(
            ap.ProblemDataError, match="gives vamp_planner-0.6.4.tar.gz the SHA-256"
        ):
            fetch.ensure_data(other, index=index.url)
    assert not fetch.is_complete(fetch.data_dir()) and list(cache.iterdir()) == []


def test_offline_says_what_to_do(cache):
    sdist = pinned(fake_sdist())
    with pytest.raises(ap.ProblemDataError) as info:
        fetch.ensure_data(sdist, index="http://127.0.0.1:9/simple")  # nothing listens there
    msg = str(info.value)
    for words in (
        "could not be fetched",
        "amsip-pin problems fetch --sdist FILE",
        "--problems DIR",
        "pip download vamp-planner==0.6.4",
        "$AMSIP_PIN_CACHE",
    ):
        assert words in msg, words
    with pytest.raises(ap.ProblemDataError, match="fetching is off"):
        fetch.ensure_data(sdist, fetch=False)
    assert list(cache.iterdir()) == []
    with Index(fake_sdist()) as index:
        with pytest.raises(ap.ProblemDataError, match="does not list vamp_planner-9.tar.gz"):
            fetch.ensure_data(
                fetch.Sdist("vamp-planner", "0.6.4", "vamp_planner-9.tar.gz", "0" * 64, 1),
                index=index.url,
            )


def test_install_a_local_sdist(cache, tmp_path):
    data = fake_sdist()
    sdist = pinned(data)
    path = tmp_path / sdist.filename
    path.write_bytes(data)
    _check_entry(fetch.ensure_data(sdist, local_sdist=path), sdist)
    with pytest.raises(ap.ProblemDataError, match="is not the pinned"):
        fetch.ensure_data(local_sdist=path)  # the real pin: another file
    with pytest.raises(ap.ProblemDataError, match="sdist file not found"):
        fetch.ensure_data(sdist, local_sdist=tmp_path / "nowhere.tar.gz")
    assert fetch.is_complete(fetch.data_dir())  # the good entry stays


def test_an_unsafe_member_is_refused(cache, tmp_path):
    inner = _tar_bytes({"../../evil.yaml": b"x: 1\n"}, "w:bz2")
    data = fake_sdist({"vamp_planner-0.6.4/resources/panda/problems.tar.bz2": inner})
    sdist = pinned(data)
    path = tmp_path / sdist.filename
    path.write_bytes(data)
    with pytest.raises(ap.ProblemDataError, match="unsafe path"):
        fetch.ensure_data(sdist, local_sdist=path)
    assert list(cache.iterdir()) == [] and not (tmp_path / "evil.yaml").exists()


def test_cache_and_index_locations(monkeypatch, tmp_path):
    monkeypatch.delenv(fetch.CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert fetch.cache_dir() == tmp_path / "xdg" / "amsip_pin"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert fetch.cache_dir() == tmp_path / "home" / ".cache" / "amsip_pin"
    monkeypatch.setenv(fetch.CACHE_ENV, str(tmp_path / "mine"))
    assert fetch.cache_dir() == tmp_path / "mine"
    monkeypatch.setenv("PIP_INDEX_URL", "https://pip.example/simple")
    assert fetch.index_url() == "https://pip.example/simple"
    monkeypatch.setenv(fetch.INDEX_ENV, "https://mine.example/simple")
    assert fetch.index_url() == "https://mine.example/simple"
    monkeypatch.delenv(fetch.INDEX_ENV)
    monkeypatch.delenv("PIP_INDEX_URL")
    monkeypatch.setattr(fetch, "_pip_config_index", lambda: None)
    assert fetch.index_url() == fetch.DEFAULT_INDEX
