"""MeshCat views without a browser: server hygiene, time-outs, throttling, export content."""

from __future__ import annotations

import base64
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin import StepFrame, scenario
from amsip_pin.apps import viz
from amsip_pin.results import Run

REPO = Path(__file__).resolve().parent.parent


def synthetic_run(
    name: str = "straight",
    duration_s: float = 2.0,
    h_s: float = 0.03,
    p: int = 3,
    controller: str = "predictive",
) -> tuple[object, Run]:
    """A scenario and a hand-made Run: every joint swings by up to 0.3 rad; ghosts offset."""
    sc = scenario(name)
    robot = sc.robot
    t = np.arange(int(round(duration_s / h_s)) + 1) * h_s
    phase = 2 * np.pi * t[:, None] / duration_s * np.arange(1, robot.nq + 1)[None, :] / robot.nq
    q = np.clip(sc.q0 + 0.3 * np.sin(phase), robot.lower, robot.upper)
    q_tilde = np.stack([q + 0.05 * (i + 1) for i in range(p)], axis=1)
    q_pred = np.stack([q - 0.05 * (i + 1) for i in range(p)], axis=1)
    if controller == "none":
        q_tilde[:] = np.nan
    r_d = np.array([sc.path(ti)[0] for ti in t])
    run = Run(
        t=t,
        q=q,
        q_meas=q,
        q_pred=q_pred,
        q_tilde=q_tilde,
        r=robot.hand_position(q),
        r_d=r_d,
        amsi=ap.amsi(robot, q),
        amsip=ap.amsip(robot, q, sc.scene),
        dist=ap.link_distances(robot, q, sc.scene),
        settings=dict(
            scenario=name,
            scenario_overrides={},
            controller=controller,
            h_s=h_s,
            n_preview=p,
            preview_s=0.3,
        ),
    )
    return sc, run


def frames_of(run: Run):
    for k in range(len(run.t)):
        yield StepFrame(
            k,
            float(run.t[k]),
            run.q[k],
            run.q_meas[k],
            run.q_pred[k],
            run.q_tilde[k],
            run.r[k],
            run.r_d[k],
        )


def listening_addresses(pid: int) -> list[tuple[str, int]]:
    """(ip, port) of the TCP sockets process `pid` listens on, read from /proc (IPv4 and 6)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            link = os.readlink(fd)
        except OSError:
            continue
        m = re.match(r"socket:\[(\d+)\]", link)
        if m:
            inodes.add(m.group(1))
    out = []
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        for line in Path(table).read_text().splitlines()[1:]:
            cols = line.split()
            local, state, inode = cols[1], cols[3], cols[9]
            if state != "0A" or inode not in inodes:  # 0A = LISTEN
                continue
            ip_hex, port_hex = local.split(":")
            if width == 8:
                ip = ".".join(str(b) for b in bytes.fromhex(ip_hex)[::-1])
            else:
                ip = "ipv6:" + ip_hex
            out.append((ip, int(port_hex, 16)))
    return out


def process_gone(pid: int, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except FileNotFoundError:
            return True
        if stat.split(")")[-1].split()[0] == "Z":  # zombie: dead, not yet reaped
            return True
        time.sleep(0.05)
    return False


@pytest.fixture
def server():
    srv = viz.MeshcatServer()
    yield srv
    srv.close()
    assert process_gone(srv.pid)


# ----- server hygiene ----------------------------------------------------------------------


def test_server_listens_on_localhost_only_and_is_killed_on_close(server):
    addrs = listening_addresses(server.pid)
    assert addrs, "the server listens on nothing"
    assert all(ip == "127.0.0.1" for ip, _ in addrs), addrs
    assert server.web_port in [port for _, port in addrs]
    assert server.web_url.startswith("http://127.0.0.1:")
    assert server.zmq_url.startswith("tcp://127.0.0.1:")
    # output drained to a regular file, not a pipe that can fill up
    out = os.readlink(f"/proc/{server.pid}/fd/1")
    assert not out.startswith("pipe:"), out
    assert "web_url=" in server.log_text()
    pid = server.pid
    server.close()
    assert process_gone(pid)
    server.close()  # idempotent


@pytest.mark.slow
def test_two_servers_get_distinct_free_ports():
    with viz.MeshcatServer() as a, viz.MeshcatServer() as b:
        assert a.web_port != b.web_port and a.zmq_url != b.zmq_url
    assert process_gone(a.pid) and process_gone(b.pid)


_CHILD = textwrap.dedent("""
    import sys, time
    from amsip_pin.apps.viz import MeshcatServer
    srv = MeshcatServer()
    print(srv.pid, flush=True)
    if sys.argv[1] == "kill-self":
        import os, signal
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(60)
""")


@pytest.mark.slow
@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT", "SIGKILL", "exit"])
def test_server_is_gone_when_the_command_ends(how):
    code = _CHILD if how != "exit" else _CHILD.replace("time.sleep(60)", "")
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "wait"], stdout=subprocess.PIPE, text=True, cwd=REPO
    )
    try:
        srv_pid = int(proc.stdout.readline())
        if how != "exit":
            proc.send_signal(getattr(signal, how))
        proc.wait(timeout=10)
        # SIGKILL skips every handler: the server's own parent watchdog ends it
        assert process_gone(srv_pid, timeout_s=5.0), f"server {srv_pid} survived {how}"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.slow
def test_get_image_without_browser_times_out_and_server_recovers():
    sc, _ = synthetic_run(duration_s=0.3)
    with viz.MeshcatServer(capture_timeout_s=1.5) as server, viz.LiveView(sc, server=server) as lv:
        # how long the caller waits is the benchmark `viewer_capture_timeout`
        with pytest.raises(ap.ViewerError, match="did not answer|no browser"):
            lv.get_image(timeout_s=1.0)
        lv.set_visible("robot", False)  # the server answers again (after its own time-out)
        assert lv.n_browsers() == 0


# ----- live view ------------------------------------------------------------------------------


def test_live_view_throttles_and_records_every_step(server):
    sc, run = synthetic_run(duration_s=3.0, h_s=0.01)
    with viz.LiveView(sc, fps=20.0, server=server) as lv:
        assert lv.url == server.web_url
        t0 = time.monotonic()
        for frame in frames_of(run):
            lv.on_step(frame)
            time.sleep(0.002)
        lv.flush()
        elapsed = time.monotonic() - t0
        assert 1 <= lv.frames_pushed <= 20.0 * elapsed + 2
        assert len(lv._trace) == len(run.t) + 1
    assert server.alive  # a server passed in is not ours to close


@pytest.mark.slow
def test_live_view_realtime_pacing(server):
    sc, run = synthetic_run(duration_s=0.5, h_s=0.05)
    with viz.LiveView(sc, realtime=True, server=server) as lv:
        t0 = time.monotonic()
        for frame in frames_of(run):
            lv.on_step(frame)
        assert time.monotonic() - t0 >= 0.5 - 0.02


@pytest.mark.slow
def test_live_view_never_makes_the_simulation_wait_for_drawing(server):
    """on_step only records: while the pusher is stuck inside a draw, every step still
    returns; afterwards the latest frame wins (frames are dropped, never queued). The cost
    of the live view is a benchmark concern, not a timed test."""
    sc, run = synthetic_run(duration_s=1.0, h_s=0.01)
    frames = list(frames_of(run))
    drawing, release = threading.Event(), threading.Event()
    with viz.LiveView(sc, server=server) as lv:
        show_pose = lv.view.show_pose

        def stuck_show_pose(*args):
            drawing.set()
            assert release.wait(30), "the test never released the draw"
            show_pose(*args)

        lv.view.show_pose = stuck_show_pose
        lv.on_step(frames[0])
        assert drawing.wait(30), "the pusher never drew"
        for f in frames[1:]:  # the pusher is blocked in the draw of frame 0
            lv.on_step(f)
        assert lv.frames_pushed == 0
        release.set()
        lv.flush(timeout_s=30)
        assert lv._pushed_k == frames[-1].k  # the latest frame was drawn ...
        assert lv.frames_pushed <= 3 < len(frames)  # ... and the ones in between dropped


def test_live_view_hides_ghosts_without_ga(server):
    sc, run = synthetic_run(duration_s=0.2, controller="none")
    with viz.LiveView(sc, server=server, controller="none") as lv:
        assert lv.view.ghosts["imaginary"] == [] and lv.view.ghosts["predicted"] == []
    with viz.LiveView(sc, server=server, controller="multi-preview") as lv:
        assert len(lv.view.ghosts["imaginary"]) == 3 and lv.view.ghosts["predicted"] == []
        for f in frames_of(run):  # NaN imaginary shapes: the ghosts are hidden, no error
            lv.on_step(f)
        lv.flush()
        assert not any(g.visible for g in lv.view.ghosts["imaginary"])


def test_live_view_ghosts_follow_the_control_law_registry(server):
    """uses_plan / uses_prediction of the law decide the ghosts; None draws both."""
    sc, _ = synthetic_run(duration_s=0.2)
    for controller, expect in ((None, (3, 3)), ("predictive", (3, 3)), ("gradient", (0, 0))):
        with viz.LiveView(sc, server=server, controller=controller) as lv:
            got = (len(lv.view.ghosts["imaginary"]), len(lv.view.ghosts["predicted"]))
        assert got == expect, controller
    with pytest.raises(ap.SettingError, match="controller"):
        viz.LiveView(sc, server=server, controller="no-such-law")
    assert server.alive


def test_bad_fps_is_rejected():
    sc, _ = synthetic_run(duration_s=0.1)
    with pytest.raises(ap.SettingError, match="fps"):
        viz.LiveView(sc, fps=0)


# ----- ellipsoids ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["pa10", "planar4"])
def test_ellipsoid_nodes_match_eq6(name, rng):
    import pinocchio as pin

    robot = ap.load_robot(name)
    q = robot.random_q(rng, 5, margin=0.1)
    scale = 0.7
    pos, quat, sc = viz._ellipsoid_transforms(robot, q, scale)
    U, s = ap.avoidance_ellipsoids(robot, q)
    ax = list(robot.task_axes)
    for t in range(len(q)):
        for j in range(robot.n_links):
            R = pin.Quaternion(quat[t, j, 3], *quat[t, j, :3]).toRotationMatrix()
            A = R @ np.diag(sc[t, j])  # drawn semi-axes (columns)
            shape = (A @ A.T)[np.ix_(ax, ax)]
            expect = (
                U[t, j]
                @ np.diag(np.maximum(scale * s[t, j], viz.ELLIPSOID_FLAT_M) ** 2)
                @ U[t, j].T
            )
            np.testing.assert_allclose(shape, expect, atol=1e-9)
            assert np.linalg.det(R) == pytest.approx(1.0)
    kin = robot.kinematics(q)
    np.testing.assert_allclose(pos, kin.r_links)
    if robot.m == 2:  # the missing axis is drawn flat
        assert np.allclose(np.sort(sc, axis=-1)[..., 0], viz.ELLIPSOID_FLAT_M)


def test_degenerate_axes_are_drawn_flat():
    robot = ap.load_robot("pa10")
    q = np.zeros(robot.nq)  # arm straight up: singular, degenerate avoidance ellipsoids
    _, _, sc = viz._ellipsoid_transforms(robot, q, 1.0)
    _, s = ap.avoidance_ellipsoids(robot, q)
    assert np.any(s < 1e-9)
    assert np.all(sc >= viz.ELLIPSOID_FLAT_M) and np.all(np.isfinite(sc))


# ----- export ----------------------------------------------------------------------------------


def _embedded_commands(html: str) -> list[dict]:
    import umsgpack

    m = re.search(r"var cmds = (\[.*?\]);", html, re.S)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in json.loads(m.group(1))]


def test_export_html_is_self_contained_and_animates_the_run(tmp_path):
    sc, run = synthetic_run(duration_s=1.0)
    path = viz.export_html(run, tmp_path / "replay.html", scenario=sc)
    assert path == tmp_path / "replay.html"
    assert [p.name for p in tmp_path.iterdir()] == ["replay.html"]  # atomic: no temp left
    html = path.read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)
    assert "viewer.connect" not in html
    cmds = _embedded_commands(html)
    anim = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anim) == 1 and cmds[-1] is anim[0]
    paths = {a["path"] for a in anim[0]["animations"]}
    assert any(p.startswith("/meshcat/robot/visuals/") for p in paths)
    assert {f"/meshcat/ellipsoids/{f}" for f in sc.robot.link_frames} <= paths
    assert any(p.startswith("/meshcat/imaginary/") for p in paths)
    assert any(p.startswith("/meshcat/predicted/") for p in paths)
    first = anim[0]["animations"][0]["clip"]["tracks"][0]
    times = np.frombuffer(first["times"].data, np.float32)
    np.testing.assert_allclose(times, run.t, atol=1e-6)
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    assert {"/meshcat/scene/target_object", "/meshcat/path"} <= objects


def test_export_html_of_a_10s_run_is_small(tmp_path):
    """The file size; the export's wall time is the benchmark `export_html`."""
    sc, run = synthetic_run(duration_s=10.0, h_s=0.03)
    assert len(run.t) == 334
    path = viz.export_html(run, tmp_path / "replay.html", scenario=sc)
    size_mb = path.stat().st_size / 1e6
    assert size_mb <= 25.0, size_mb


def test_export_html_without_ga_has_no_ghosts(tmp_path):
    sc, run = synthetic_run(duration_s=0.3, controller="none")
    cmds = _embedded_commands(viz.static_html(run, scenario=sc))
    assert not any(
        "/imaginary/" in c["path"] or "/predicted/" in c["path"]
        for c in cmds
        if c["type"] == "set_object"
    )


def test_export_draws_predicted_ghosts_only_for_a_law_that_predicts():
    def ghost_kinds(run):
        cmds = _embedded_commands(viz.static_html(run, scenario=sc))
        return {
            k
            for c in cmds
            if c["type"] == "set_object"
            for k in ("imaginary", "predicted")
            if f"/{k}/" in c["path"]
        }

    sc, run = synthetic_run(duration_s=0.3, controller="multi-preview")
    assert ghost_kinds(run) == {"imaginary"}
    del run.settings["controller"]  # a run file without a controller: drawn as for None
    assert ghost_kinds(run) == {"imaginary", "predicted"}


def test_export_to_missing_folder_raises(tmp_path):
    sc, run = synthetic_run(duration_s=0.1)
    with pytest.raises(ap.RunFileError):
        viz.export_html(run, tmp_path / "nope" / "replay.html", scenario=sc)


def test_replay_on_a_server(server):
    sc, run = synthetic_run(duration_s=0.5)
    with viz.replay(run, server=server, scenario=sc) as rv:
        assert rv.url == server.web_url
    assert server.alive
    rv = viz.replay(run, scenario=sc)  # its own server, ended by close()
    pid = rv.server.pid
    rv.close()
    assert process_gone(pid)


# ----- wait ------------------------------------------------------------------------------------


def test_wait_returns_on_timeout_and_on_sigterm():
    res = viz.wait(0.2)
    assert res.reason == "timeout" and res.waited_s >= 0.19
    threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGTERM)).start()
    res = viz.wait(10.0)
    assert res.reason == "sigterm" and res.waited_s < 5.0
    with pytest.raises(ap.SettingError):
        viz.wait(-1)


@pytest.mark.slow
def test_the_viewer_timings_are_benchmarks():
    """The wall-clock bounds of the viewer live in the benchmark suite, not in these tests."""
    from benchmarks.suite import BENCHMARKS

    assert {"viewer_capture_timeout", "export_html", "browser_first_frame"} <= set(BENCHMARKS)
    res = BENCHMARKS["export_html"](True)
    assert res["frames"] == 334 and 0 < res["size_MB"] <= 25.0 and res["best_s"] > 0


def test_export_draws_the_collision_geometry_and_animates_the_closest_pair():
    """show_collision draws every collision geometry (node ``collision``) and animates it; the
    closest pair's witness points follow the run, |p2 - p1| = the whole-body clearance."""
    from amsip_pin.avoidance.body import body_clearance

    sc, run = synthetic_run(duration_s=0.6, controller="none")
    plain = _embedded_commands(viz.static_html(run, scenario=sc))
    assert not any(c["path"].startswith("/meshcat/collision") for c in plain)
    cmds = _embedded_commands(viz.static_html(run, scenario=sc, show_collision=True))
    objects = [c["path"] for c in cmds if c["type"] == "set_object"]
    drawn = [p for p in objects if p.startswith("/meshcat/collision/")]
    assert len(drawn) == sc.robot.collision.ngeoms == 11
    assert {"/meshcat/closest/p1", "/meshcat/closest/p2", "/meshcat/closest/gap"} <= set(objects)
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    tracks = {a["path"]: a["clip"]["tracks"] for a in anim["animations"]}
    assert sum(p.startswith("/meshcat/collision/") for p in tracks) == 11

    def values(path, k=0):
        return np.frombuffer(tracks[path][k]["values"].data, np.float32).reshape(len(run.t), -1)

    gap = np.linalg.norm(values("/meshcat/closest/p2") - values("/meshcat/closest/p1"), axis=1)
    d = body_clearance(sc.robot, run.q, sc.scene)
    np.testing.assert_allclose(gap, np.abs(d), atol=1e-5)  # float32 positions
    np.testing.assert_allclose(values("/meshcat/closest/gap", 2)[:, 1], gap, atol=1e-5)
    html = viz.static_html(run, scenario=sc, show_collision=True)
    assert "collision geometry" in html and "closest pair" in html  # the legend
