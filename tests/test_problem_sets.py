"""MotionBenchMaker's problem sets (`amsip_pin.problems.sets`, `models`, `validity`) on the
vendored problems and robot (tests/data/mbm); the whole dev archive where the shared data
folder has it (skipped otherwise).

Reference facts (issue 29): under the set's own Panda the goals of cage 1, 2 and
table_under_pick 3 clear the scene by 12.8, 19.1 and 24.1 mm (coal on the exact meshes);
under example-robot-data's Panda with its fingers open (0.04 m) cage 1 and 2 are in
collision by 11.7 and 1.7 mm and table_under_pick 3 is outside the joint limits.
"""

from __future__ import annotations

import tarfile
from pathlib import Path

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.avoidance.body import BodyDistances
from amsip_pin.kinematics.collision import build_collision
from amsip_pin.problems import (
    hold_joints,
    load_problems,
    problem_robot,
    problem_set,
    problem_sets,
)

DATA = Path(__file__).resolve().parent / "data" / "mbm"
DEV_ARCHIVE = Path(__file__).resolve().parents[2] / "shared" / "data" / "mbm_panda_problems.tar.bz2"
FINGERS_OPEN = {"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}


@pytest.fixture(autouse=True)
def no_fetch(monkeypatch, tmp_path):
    """No test here may download: an empty cache, and a fetch is an error."""
    from amsip_pin.problems import fetch

    monkeypatch.setenv(fetch.CACHE_ENV, str(tmp_path / "empty-cache"))

    def refuse(*args, **kwargs):
        raise AssertionError("a test tried to fetch")

    monkeypatch.setattr(fetch, "find_file", refuse)


@pytest.fixture(scope="module")
def own() -> ap.Robot:
    return problem_robot(problems_dir=DATA)


@pytest.fixture(scope="module")
def erd_open() -> ap.Robot:
    return hold_joints(ap.load_robot("panda"), FINGERS_OPEN, name="panda-open")


def test_the_registry():
    (pset,) = problem_sets()
    assert pset is problem_set("panda") and pset.model_name == "mbm-panda"
    assert pset.families == (
        "table_pick", "table_under_pick", "box", "bookshelf_small", "bookshelf_tall",
        "bookshelf_thin", "cage",
    )  # fmt: skip
    assert pset.per_family == 100 and "Apache-2.0" in pset.source
    with pytest.raises(ap.SettingError, match="panda"):
        problem_set("ur5")


# ----- the set's own robot model ------------------------------------------------------------


def test_the_sets_panda_has_the_kinematics_of_the_named_panda(own, panda):
    assert own.name == "mbm-panda" and own.urdf_path == (DATA / "panda.urdf").resolve()
    assert own.link_frames == panda.link_frames and own.hand_frame == panda.hand_frame
    assert own.segments == panda.segments and own.task_axes == panda.task_axes
    assert own.generic_ranks == panda.generic_ranks
    assert [str(n) for n in own.model.names] == [str(n) for n in panda.model.names]
    Q = panda.random_q(np.random.default_rng(29), 300)
    a, b = own.kinematics(Q), panda.kinematics(Q)
    for name in ("r_hand", "r_links", "seg_a", "seg_b"):  # [m]
        assert np.abs(getattr(a, name) - getattr(b, name)).max() < 1e-11, name
    # robowflex writes pi/2 as 1.57079632679 (4.9e-12 rad short) at six joints: the hand's
    # rotation differs by up to ~3e-11 (example-robot-data writes 1.5707963267948966)
    assert np.abs(a.R_hand - b.R_hand).max() < 5e-11
    assert np.abs(a.J_hand - b.J_hand).max() < 1e-10
    # its own limits: robowflex's are wider (joint 1: +-2.9671 against +-2.8973)
    assert own.upper[0] == 2.9671 and panda.upper[0] == 2.8973
    assert np.all(own.lower <= panda.lower) and np.all(own.upper >= panda.upper)


def test_the_sets_panda_has_its_own_collision_geometry(own, panda):
    names = [o.name for o in own.collision.geometryObjects]
    assert names[-3:] == ["panda_hand_0", "panda_leftfinger_0", "panda_rightfinger_0"]
    assert len(names) == 11 and len(own.collision.collisionPairs) > 0
    assert own.srdf_path == (DATA / "panda.srdf").resolve()
    assert problem_robot(problems_dir=DATA) is own  # loaded once per folder


def test_hold_joints(panda, erd_open):
    assert erd_open.name == "panda-open" and erd_open.nq == 7
    q = panda.random_q(np.random.default_rng(1))
    assert np.allclose(erd_open.hand_position(q), panda.hand_position(q), atol=1e-14)
    fid = erd_open.frame_id("panda_leftfinger")
    data = erd_open.model.createData()
    import pinocchio as pin

    pin.framesForwardKinematics(erd_open.model, data, np.zeros(7))
    hand = data.oMf[erd_open.frame_id("panda_hand")]
    assert np.allclose((hand.inverse() * data.oMf[fid]).translation, [0, 0.04, 0.0584])
    with pytest.raises(ap.SettingError, match="joints outside q: panda_finger_joint1"):
        hold_joints(panda, {"panda_joint1": 0.1})


# ----- problems -----------------------------------------------------------------------------


def test_load_the_vendored_problems(own):
    problems = load_problems(problems_dir=DATA)
    assert [p.name for p in problems] == [
        "table_pick/1", "table_under_pick/1", "table_under_pick/3", "box/1",
        "bookshelf_small/1", "bookshelf_tall/1", "bookshelf_thin/1", "cage/1", "cage/2",
    ]  # fmt: skip
    p = problems[-1]
    assert p.set == "panda" and p.robot is own and p.index == 2
    assert p.scene_path == DATA / "problems" / "cage_panda" / "scene0002.yaml"
    assert p.request.path == DATA / "problems" / "cage_panda" / "request0002.yaml"
    assert p.scene.primitives == ap.load_planning_scene(p.scene_path).primitives
    assert np.array_equal(p.q_goal, ap.load_motion_request(p.request.path, own).q_goal)
    assert p.object_ids[0] == "Cube1" and len(p.object_ids) == len(p.scene.primitives)
    # selections: families, the first n, numbers (1 is scene0001)
    assert [q.name for q in load_problems(scenes="cage", problems_dir=DATA)] == ["cage/1", "cage/2"]
    assert [q.name for q in load_problems(scenes=["cage", "box"], n=1, problems_dir=DATA)] == [
        "cage/1", "box/1",
    ]  # fmt: skip
    assert [q.name for q in load_problems(problems=[2, 3], problems_dir=DATA)] == [
        "table_under_pick/3", "cage/2",
    ]  # fmt: skip
    assert ap.problems.available(problems_dir=DATA)["cage"] == (1, 2)
    assert ap.problems.available() == {}  # nothing cached, nothing fetched


def test_bad_selections(tmp_path):
    with pytest.raises(ap.SettingError, match="families of the set: table_pick"):
        load_problems(scenes="kitchen", problems_dir=DATA)
    with pytest.raises(ap.SettingError, match="n"):
        load_problems(n=0, problems_dir=DATA)
    with pytest.raises(ap.SettingError, match="problems"):
        load_problems(problems=[0], problems_dir=DATA)
    with pytest.raises(ap.ProblemDataError, match="holds no problems"):
        load_problems(problems_dir=tmp_path)
    with pytest.raises(ap.ProblemDataError, match="fetching is off"):
        load_problems(fetch=False)


def test_a_problems_folder_without_the_robot_uses_the_cache(tmp_path):
    (tmp_path / "cage_panda").mkdir()
    for f in (DATA / "problems" / "cage_panda").iterdir():
        (tmp_path / "cage_panda" / f.name).write_bytes(f.read_bytes())
    with pytest.raises(ap.ProblemDataError, match="fetching is off"):
        load_problems(problems_dir=tmp_path, fetch=False)  # the model: from the cache
    got = load_problems(problems_dir=tmp_path, model=problem_robot(problems_dir=DATA))
    assert [p.name for p in got] == ["cage/1", "cage/2"]


# ----- validity ---------------------------------------------------------------------------------


def problem(family: str, index: int, model=None) -> ap.problems.Problem:
    (p,) = load_problems(scenes=family, problems=index, problems_dir=DATA, model=model)
    return p


def test_under_the_sets_own_model_the_reference_goals_clear(own):
    for (family, index), mm in {("cage", 1): 12.8, ("cage", 2): 19.1,
                                ("table_under_pick", 3): 24.1}.items():  # fmt: skip
        p = problem(family, index)
        check = p.check()
        assert check.status == "ok" and check.ok and p.check() is check  # computed once
        # the hulls contain the meshes: at most their 0.38 mm offset below the exact value
        assert mm - 0.45 < check.goal_clearance_m * 1e3 <= mm + 0.05, (p.name, check)
        assert check.goal_self_clearance_m > 0.015 and check.goal_limit_excess == 0
        # the exact meshes (coal's BVH distance) give the numbers
        exact = BodyDistances(own, p.scene, collision=build_collision(own, meshes="mesh"))
        d, _ = exact.clearances(p.q_goal[None])
        assert d[0] * 1e3 == pytest.approx(mm, abs=0.05), p.name


def test_under_example_robot_datas_panda(panda, erd_open):
    # fingers open (0.04 m, as near the set's 6.5 cm as its limits allow): the facts
    c1, c2 = (problem("cage", k, erd_open).check() for k in (1, 2))
    assert c1.status == c2.status == "goal_in_collision"
    assert c1.goal_clearance_m * 1e3 == pytest.approx(-11.7, abs=0.05)
    assert c2.goal_clearance_m * 1e3 == pytest.approx(-1.7, abs=0.05)
    t3 = problem("table_under_pick", 3, erd_open).check()
    assert t3.status == "goal_outside_limits"
    assert t3.goal_limit_excess == pytest.approx(0.0270, abs=1e-4)  # joint 4 past -0.0698
    assert t3.goal_clearance_m > 0  # outside the limits, though clear of the scene
    # ap.load_robot("panda") itself holds the fingers closed (0): deeper in the cube
    closed = [problem("cage", k, "panda").check() for k in (1, 2)]
    assert [c.status for c in closed] == ["goal_in_collision"] * 2
    assert closed[0].goal_clearance_m * 1e3 == pytest.approx(-17.4, abs=0.1)
    assert closed[1].goal_clearance_m * 1e3 == pytest.approx(-13.0, abs=0.1)
    assert all(
        p.status == "ok" for p in load_problems(scenes="box", problems_dir=DATA, model=erd_open)
    )


def test_the_status_order(own):
    from amsip_pin.problems.validity import STATUSES, check_configurations

    p = problem("cage", 1)
    q_out = p.q_start.copy()
    q_out[0] = own.upper[0] + 0.1
    assert check_configurations(own, p.scene, q_out, p.q_goal).status == "start_outside_limits"
    assert check_configurations(own, p.scene, p.q_start, q_out).status == "goal_outside_limits"
    base = ap.Scene([ap.Box(own.hand_position(p.q_start), (0.05, 0.05, 0.05))])
    c = check_configurations(own, base, p.q_start, p.q_goal)
    assert c.status == "start_in_collision" and c.start_clearance_m < 0
    assert c.start_margin_m == min(c.start_clearance_m, c.start_self_clearance_m)
    assert check_configurations(own, None, p.q_start, p.q_goal).goal_clearance_m == np.inf
    assert STATUSES[0] == "ok" and len(STATUSES) == 5


@pytest.mark.slow
@pytest.mark.skipif(not DEV_ARCHIVE.is_file(), reason="the dev archive is not here")
def test_the_whole_dev_archive(tmp_path, own, panda, erd_open):
    with tarfile.open(DEV_ARCHIVE) as tar:
        tar.extractall(tmp_path, filter="data")
    counts = {}
    for name, model in (("own", own), ("erd_open", erd_open), ("erd", panda)):
        problems = load_problems(problems_dir=tmp_path, model=model)
        assert len(problems) == 700
        statuses = [p.status for p in problems]
        counts[name] = {s: statuses.count(s) for s in set(statuses)}
        if name == "erd_open":
            bad = {p.name for p in problems if p.status == "goal_outside_limits"}
            assert bad == {"table_pick/31", "table_pick/49", "table_under_pick/3",
                           "table_under_pick/97"}  # fmt: skip
            assert all(p.family == "cage" for p in problems if p.status == "goal_in_collision")
    assert counts["own"] == {"ok": 700}
    assert counts["erd_open"] == {"ok": 626, "goal_outside_limits": 4, "goal_in_collision": 70}
    assert counts["erd"] == {"goal_outside_limits": 4, "goal_in_collision": 696}
