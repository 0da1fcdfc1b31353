"""Benchmarks of the safety layer: the QP per control period on the PA10, the whole-body
filter on the Panda against the link capsules, and the Panda's convex hulls against its
meshes (how conservative, how fast)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .registry import benchmark


def pa10_four_obstacles():
    """`straight` with 4 primitives: the workpiece, the fixture and two spheres (radius
    40 mm) centred on the forearm's axis where the plain pseudo-inverse moves it late in the
    run (s = 0.7 at the end, s = 0.9 at 3/4 of it), 0.2-0.4 m from the arm's start, so that
    "none" collides and the dampers act."""
    import amsip_pin as ap

    sc = ap.scenario("straight")
    kin = sc.robot.kinematics(ap.simulate(sc, controller="none").q)
    T = len(kin.seg_a)
    a, b = kin.seg_a[:, 1], kin.seg_b[:, 1]  # the forearm
    extra = [
        ap.Sphere(center=tuple(a[k] + s * (b[k] - a[k])), radius=0.04)
        for k, s in ((T - 1, 0.7), ((3 * T) // 4, 0.9))
    ]
    scene = ap.Scene([*sc.scene.primitives, *extra], rho=sc.scene.rho)
    return ap.Scenario("straight-4", sc.robot, scene, sc.path, sc.q0, sc.duration_s)


@benchmark("safety_qp")
def bench_safety_qp(quick: bool) -> dict:
    """The safety layer's QP per control period, PA10 with 4 obstacles (`pa10_four_obstacles`),
    every controller without a GA plus multi-preview, safety on: the QP solve (DAQP, the
    active whole-body rows) of the periods where q'_d violated a constraint, and the whole
    filter (kinematics, whole-body distances, constraint rows, QP, end-of-step check) of every
    period. Median and 95th percentile; the clearance is the whole body's."""
    import amsip_pin as ap
    from amsip_pin.sim.loop import build_simulation, run_simulation

    sc = pa10_four_obstacles()
    controllers = ("none", "park", "neo") if quick else ("none", "gradient", "park", "neo")
    rows, solves, filters = [], [], []
    for controller in controllers:
        settings = ap.SimSettings(scenario=sc.name, controller=controller, safety=True,
                                  given_scenario=True)  # fmt: skip
        sim = build_simulation(settings, sc)
        run = run_simulation(sim)
        layer = sim.safety
        if layer is None:  # cannot happen: the settings have safety=True
            raise RuntimeError("the safety benchmark built no safety layer")
        qp_ms = np.array(layer.qp.solve_times) * 1e3
        filter_ms = np.array(layer.filter_times) * 1e3
        solves += list(qp_ms)
        filters += list(filter_ms)
        st = run.resolved["safety"]
        rows.append(
            {
                "controller": controller,
                "periods": st["periods"],
                "qp_solves": st["qp_solves"],
                "qp_median_ms": float(np.median(qp_ms)) if qp_ms.size else None,
                "filter_median_ms": float(np.median(filter_ms)),
                "min_clearance_mm": float(np.min(np.asarray(run.clearance))) * 1e3,  # whole body
            }
        )
    qp_all, filt_all = np.array(solves), np.array(filters)
    return {
        "obstacles": len(sc.scene.primitives),
        "rows": rows,
        "qp_solves": int(qp_all.size),
        "qp_median_ms": float(np.median(qp_all)),
        "qp_p95_ms": float(np.percentile(qp_all, 95)),
        "filter_median_ms": float(np.median(filt_all)),
        "filter_p95_ms": float(np.percentile(filt_all, 95)),
        "d_safe_mm": 20.0,
        "worst_clearance_mm": min(r["min_clearance_mm"] for r in rows),
        "target_ms": 0.2,
        "meets_target": float(np.median(qp_all)) <= 0.2,
    }


def panda_four_obstacles():
    """The first random Panda scene (seed 0) with 4 obstacles."""
    import amsip_pin as ap

    for i in range(100):
        sc = ap.scenario("random", robot="panda", seed=0, index=i)
        if len(sc.scene.primitives) == 4:
            return sc
    raise RuntimeError("no random Panda scene with 4 obstacles in the first 100")


def _filter_times(sc, controller: str, layer: str) -> tuple[np.ndarray, dict, float]:
    """Filter wall times [ms], safety stats and whole-body minimum [m] of one safety-on run
    with the `layer`: "whole-body" (`SafetyFilter.from_settings`), "capsules" (today's link
    capsules and warm-started proxsuite QP) or "capsules-daqp"."""
    import amsip_pin as ap
    from amsip_pin.control.safety import DamperQP, Dampers, SafetyFilter
    from amsip_pin.sim.loop import build_simulation, run_simulation

    extra: dict[str, Any] = (
        {"predictor": "kalman", "order": 1} if controller == "predictive" else {}
    )
    s = ap.SimSettings(scenario=sc.name, scenario_overrides=sc.overrides, controller=controller,
                       safety=True, **extra)  # fmt: skip
    sim = build_simulation(s, sc)
    if layer != "whole-body":
        dampers = Dampers(sc.robot, sc.scene, s.d_safe, s.d_influence, s.damper_gain, s.h_s)
        layer_filter = SafetyFilter(sc.robot, sc.scene, dampers)
        if layer == "capsules":
            layer_filter.qp = DamperQP(sc.robot.nq, dampers.n_rows)  # type: ignore[assignment]
        sim.controller.safety = layer_filter
    run = run_simulation(sim)
    if sim.safety is None or run.clearance is None:  # cannot happen: safety=True
        raise RuntimeError("the benchmark built no safety layer")
    return (
        np.array(sim.safety.filter_times) * 1e3,
        sim.safety.stats().to_dict(),
        float(run.clearance.min()),
    )


@benchmark("wholebody_safety")
def bench_wholebody_safety(quick: bool) -> dict:
    """The whole-body safety period against today's filter (link capsules, warm-started
    proxsuite QP) and the capsules with DAQP, in the same process, alternating: the Panda on
    its first random scene with 4 obstacles (`panda_four_obstacles`), controllers none,
    multi-preview, neo (quick: none, neo); median and 95th percentile of every period's filter
    time, rows and coal pairs per period, and the whole-body minimum each run reached."""
    sc = panda_four_obstacles()
    controllers = ("none", "neo") if quick else ("none", "multi-preview", "neo")
    layers = ("whole-body", "capsules", "capsules-daqp")
    for layer in layers:  # warm-up: numba, coal, the first QP
        _filter_times(sc, "none", layer)
    times: dict[str, list[float]] = {layer: [] for layer in layers}
    rows = []
    for controller in controllers:
        for layer in layers if controller != "multi-preview" else layers[::-1]:
            ms, st, clearance = _filter_times(sc, controller, layer)
            times[layer] += list(ms)
            rows.append(
                {
                    "controller": controller,
                    "layer": layer,
                    "median_ms": float(np.median(ms)),
                    "p95_ms": float(np.percentile(ms, 95)),
                    "mean_rows": st["mean_rows"],
                    "mean_exact_pairs": st["mean_exact_pairs"],
                    "pairs": st["pairs"],
                    "qp_solves": st["qp_solves"],
                    "whole_body_min_mm": clearance * 1e3,
                }
            )
    summary = {
        layer: {
            "median_ms": float(np.median(t)),
            "p95_ms": float(np.percentile(t, 95)),
        }
        for layer, t in times.items()
    }
    wb = summary["whole-body"]["median_ms"]
    return {
        "scene": sc.overrides,
        "obstacles": len(sc.scene.primitives),
        "rows": rows,
        "summary": summary,
        "ratio_vs_today": wb / summary["capsules"]["median_ms"],
        "target_ms": 0.5,
        "meets_target": wb <= 0.5,
    }


@benchmark("collision_hulls")
def bench_collision_hulls(quick: bool) -> dict:
    """How conservative the Panda's convex hulls are: the distance to the hull against coal's
    exact distance to the mesh (BVH), obstacle pairs (random spheres, boxes and capsules near
    the arm) and self pairs, over random configurations (300 quick, 2000): the error
    d_mesh - d_hull where both are apart (>= 0: conservative), its median, 99th percentile
    and maximum; the same for the whole-body clearance (the minimum over pairs); the pairs
    whose hulls overlap while their meshes' surfaces are apart (one inside the other: the
    mesh distance misses it); and coal's time per pair, hull vs mesh."""
    import amsip_pin as ap
    from amsip_pin.avoidance.body import BodyDistances
    from amsip_pin.kinematics.collision import build_collision

    robot = ap.load_robot("panda")
    rng = np.random.default_rng(0)
    n = 300 if quick else 2000
    mesh = build_collision(robot, meshes="mesh")
    pair_err, clear_err, self_err = [], [], []
    t_hull = t_mesh = 0.0
    pairs = nested = 0
    Q = robot.random_q(rng, n)
    for k, q in enumerate(Q):
        if k % 50 == 0:  # a new scene every 50 configurations: 3 primitives near the arm
            kin = robot.kinematics(q)
            centre = kin.r_hand[0] + rng.normal(scale=0.15, size=(3, 3))
            scene = ap.Scene(
                [
                    ap.Sphere(center=tuple(centre[0]), radius=float(rng.uniform(0.03, 0.1))),
                    ap.Box(center=tuple(centre[1]), size=tuple(rng.uniform(0.05, 0.2, 3))),
                    ap.Capsule(
                        a=tuple(centre[2]),
                        b=tuple(centre[2] + rng.normal(scale=0.1, size=3)),
                        radius=float(rng.uniform(0.02, 0.06)),
                    ),  # fmt: skip
                ]
            )
            hull_body, mesh_body = BodyDistances(robot, scene), BodyDistances(robot, scene, mesh)
        hull_body.update(q, jacobians=False)
        mesh_body.update(q, jacobians=False)
        t0 = time.perf_counter()
        dh = hull_body.all_distances()
        t1 = time.perf_counter()
        dm = mesh_body.all_distances()
        t_hull, t_mesh = t_hull + t1 - t0, t_mesh + time.perf_counter() - t1
        pairs += len(dh)
        m = hull_body.n_obstacle_pairs
        # both apart: a mesh's distance is between surfaces, so a shape inside another (a
        # finger inside the base at a random configuration) is "apart" to the mesh
        apart = (dm > 1e-6) & (dh > 0)
        nested += int(np.sum((dm > 1e-6) & (dh <= 0)))
        pair_err += list((dm - dh)[:m][apart[:m]])
        self_err += list((dm - dh)[m:][apart[m:]])
        if dm[:m].min() > 1e-6 and dh[:m].min() > 0:
            clear_err.append(float(dm[:m].min() - dh[:m].min()))

    def stats(e) -> dict:
        e = np.asarray(e, float)
        return {
            "n": int(e.size),
            "median_mm": float(np.median(e)) * 1e3,
            "p99_mm": float(np.percentile(e, 99)) * 1e3,
            "max_mm": float(e.max()) * 1e3,
            "min_mm": float(e.min()) * 1e3,  # < 0 would be a hull distance above the mesh's
        }

    return {
        "configurations": n,
        "obstacle_pairs": stats(pair_err),
        "self_pairs": stats(self_err),
        "clearance": stats(clear_err),
        "overlap_missed_by_the_mesh": nested,
        "hull_us_per_pair": t_hull / pairs * 1e6,
        "mesh_us_per_pair": t_mesh / pairs * 1e6,
    }
