"""The kernels' first call: one line on stderr when they compile (not when numba loads them
from its cache), the cache of a read-only install in the user-wide folder, a process
without any writable cache folder still running, and one compiled signature per kernel.
Each case runs a fresh child process with its own empty cache folders."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin._kernel import jit as kjit

REPO = Path(__file__).resolve().parent.parent
NOTICE = "amsip_pin: compiling kernels"


def _run(code: str, env: dict[str, str], cwd: Path, drop_root: bool = False) -> tuple[str, str]:
    """Run `code` in a child (as a non-privileged root with `drop_root`: root writes into
    read-only folders otherwise); its (stdout, stderr); fails the test on an error."""
    cmd = [sys.executable, "-c", textwrap.dedent(code)]
    if drop_root and os.geteuid() == 0:
        caps = "-dac_override,-dac_read_search,-fowner"
        cmd = ["setpriv", f"--inh-caps={caps}", f"--bounding-set={caps}", *cmd]
    res = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout, res.stderr


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    return {**env, "NUMBA_NUM_THREADS": "1", **extra}


def _tiny_module(folder: Path) -> Path:
    """A module of two small functions compiled with the kernels' decorator."""
    folder.mkdir()
    (folder / "tiny_kernels.py").write_text(
        "from amsip_pin._kernel.jit import jit\n\n\n"
        "@jit\ndef add_one(x):\n    return x + 1.0\n\n\n"
        "@jit\ndef twice(x):\n    return 2.0 * add_one(x)\n"
    )
    return folder


def test_the_notice_is_printed_once_when_kernels_compile_and_not_when_they_load(tmp_path):
    mods = _tiny_module(tmp_path / "mods")
    env = _env(NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=f"{mods}:{REPO}")
    code = "import tiny_kernels as t; print(t.twice(1.0), t.add_one(2.0))"
    out, err = _run(code, env, tmp_path)
    assert out.split() == ["4.0", "3.0"]
    assert err.count(NOTICE) == 1  # two kernels compiled, one line
    assert err.strip() == kjit.compile_notice()
    out, err = _run(code, env, tmp_path)  # loaded from the cache: no line
    assert out.split() == ["4.0", "3.0"]
    assert NOTICE not in err


def test_a_notice_shown_by_a_child_of_the_run_is_not_printed_again(tmp_path):
    """`jit.notice_shown()` (what `reproduce` calls after its compiling child printed the
    line): the process's own first compile prints nothing more."""
    mods = _tiny_module(tmp_path / "mods")
    env = _env(NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=f"{mods}:{REPO}")
    code = (
        "from amsip_pin._kernel.jit import notice_shown; notice_shown()\n"
        "import tiny_kernels as t; print(t.twice(1.0))"
    )
    out, err = _run(code, env, tmp_path)
    assert out.split() == ["4.0"] and NOTICE not in err


def test_no_notice_for_numba_functions_that_are_not_kernels(tmp_path):
    env = _env(NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(REPO))
    code = """
        import numba
        import amsip_pin._kernel.jit
        print(numba.njit(lambda x: x + 1)(1))
    """
    out, err = _run(code, env, tmp_path)
    assert out.strip() == "2" and NOTICE not in err


def _read_only_copy(tmp_path: Path) -> Path:
    """amsip_pin and urdf/ copied to a folder nobody may write (no compiled caches)."""
    pkg = tmp_path / "pkg"
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc")
    shutil.copytree(REPO / "amsip_pin", pkg / "amsip_pin", ignore=ignore)
    shutil.copytree(REPO / "urdf", pkg / "urdf")
    for p in [pkg, *pkg.rglob("*")]:
        p.chmod(p.stat().st_mode & ~0o222)
    return pkg


def _make_writable(folder: Path) -> None:
    for p in [folder, *folder.rglob("*")]:
        p.chmod(p.stat().st_mode | 0o200)


_HAND = """
    import numpy as np
    import amsip_pin as ap
    from amsip_pin._kernel import jit
    from amsip_pin.kinematics.ik import HandKinematics
    J, r = HandKinematics(ap.load_robot("pa10"))(np.zeros(7))
    print(ap.__file__, jit.CACHED, float(np.abs(J).sum()))
"""

needs_setpriv = pytest.mark.skipif(
    os.geteuid() == 0 and shutil.which("setpriv") is None,
    reason="root writes into read-only folders; setpriv is needed to drop that right",
)


@pytest.mark.slow
@needs_setpriv
def test_a_read_only_install_caches_its_kernels_in_the_user_cache_folder(tmp_path):
    pkg = _read_only_copy(tmp_path)
    home, xdg = tmp_path / "home", tmp_path / "xdg"
    home.mkdir()
    env = _env(PYTHONPATH=str(pkg), HOME=str(home), XDG_CACHE_HOME=str(xdg))
    try:
        out, err = _run(_HAND, env, tmp_path, drop_root=True)
        file, cached, total = out.split()
        assert Path(file).is_relative_to(pkg) and cached == "True"
        assert err.count(NOTICE) == 1
        user_wide = sorted(p.name for p in (xdg / "numba").rglob("*.nbi"))
        assert any(name.startswith("hand.hand_kinematics") for name in user_wide), user_wide
        assert not list(pkg.rglob("*.nbi"))  # nothing written into the package
        out2, err2 = _run(_HAND, env, tmp_path, drop_root=True)  # warm: loaded, no notice
        assert out2 == out and NOTICE not in err2
    finally:
        _make_writable(pkg)


@pytest.mark.slow
@needs_setpriv
def test_without_any_writable_cache_folder_the_kernels_still_run(tmp_path):
    pkg = _read_only_copy(tmp_path)
    home = tmp_path / "home"
    home.mkdir()
    home.chmod(0o555)
    env = _env(PYTHONPATH=str(pkg), HOME=str(home), XDG_CACHE_HOME=str(home / "cache"))
    try:
        out, err = _run(_HAND, env, tmp_path, drop_root=True)
        assert out.split()[1] == "False"
        assert err.count(NOTICE) == 1 and "NUMBA_CACHE_DIR" in err
        assert not list(tmp_path.rglob("*.nbi"))
    finally:
        _make_writable(pkg)
        home.chmod(0o755)


def _workload(robots) -> None:
    """Every public entry to the compiled kernels, with inputs of several layouts."""
    from amsip_pin.kinematics.ik import HandKinematics
    from amsip_pin.planning.evaluator import PopulationEvaluator

    scene = ap.Scene([ap.Sphere(center=(0.4, 0.3, 0.6), radius=0.1)])
    for robot in robots:
        Q = robot.random_q(np.random.default_rng(0), 300)
        q = Q[0]
        for fn in (ap.amsi, ap.manipulability, ap.shape_indices, ap.avoidance_matrices):
            fn(robot, Q)
            fn(robot, q)
            fn(robot, Q[::2])  # a strided view
            fn(robot, np.asfortranarray(Q))
        ap.amsip(robot, Q, scene)
        ap.amsip(robot, list(q), scene)
        for parallel in (False, True):
            PopulationEvaluator(robot, scene, parallel=parallel).evaluate(Q[:, :][::-1])
        hand = HandKinematics(robot)
        hand(q)
        hand(list(q))
        hand(Q[: robot.nq, 0])  # a strided vector
        ga = ap.OneStepGA(robot, scene, n_preview=3, population=64, seed=0, q0=q)
        ga.step(np.tile(robot.hand_task(q), (3, 1)))
    sc = ap.scenario("straight")
    ap.simulate(sc, controller="predictive", duration_s=0.1)
    ap.simulate(sc, controller="multi-preview", safety=True, duration_s=0.1)
    ap.simulate(ap.random_scenes(1, robot="panda", task="pose")[0], duration_s=0.05)


def test_each_kernel_is_called_with_one_signature(pa10, panda, monkeypatch):
    """Each kernel compiles (and caches) one specialisation, whoever calls it, with whatever
    array layout: the callers make every argument one fixed type (`_compiled.call_kernel`,
    which also skips numba's dispatch from the second call on, so a second type would not
    even be seen by the dispatcher; hence the types are recorded here at the call). The
    compiled functions called directly from Python (`avoidance.body`, `avoidance.witness`)
    are dispatched by numba, which keeps their signatures. (The kernels' own helpers are
    not checked: numba records their signatures only when it compiles them, in a process
    with a cold cache.)"""
    import numba

    from amsip_pin.avoidance import body, witness
    from amsip_pin.kinematics import _compiled, ik

    seen: dict = {}
    real = _compiled.call_kernel

    def recording(dispatcher, *args):
        seen.setdefault(dispatcher, set()).add(tuple(numba.typeof(a) for a in args))
        return real(dispatcher, *args)

    for module in (_compiled, ik):  # the evaluator calls through ThreadChoice.run
        monkeypatch.setattr(module, "call_kernel", recording)
    _workload([pa10, panda, ap.load_robot("panda", task_axes="pose")])
    names = {d.py_func.__name__ for d in seen}
    assert names >= {"evaluate_rows", "matrices_rows", "hand_kinematics", "hand_velocity"}
    assert "pose_velocity" in names  # the pose task's law, its own kernel
    direct = [body._bounds, body._rates, witness._closest_kernel]
    for d in direct:
        seen[d] = set(d.signatures)
    assert body._bounds.signatures and body._rates.signatures
    many = {d.py_func.__name__: sigs for d, sigs in seen.items() if len(sigs) > 1}
    assert not many
