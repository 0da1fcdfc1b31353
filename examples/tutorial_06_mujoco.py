"""Tutorial 6: MuJoCo as the plant: real contacts, the safety layer, and MuJoCo's viewer."""

import argparse
import os
import time
from pathlib import Path

import matplotlib
import numpy as np

import amsip_pin as ap

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration-s", type=float, default=6.0, help="simulated time [s]")
    parser.add_argument("--controller", default="none", help="none | multi-preview | "
                        "predictive | gradient | park | neo")  # fmt: skip
    parser.add_argument("--out", default="results/tutorial_06_mujoco.png", help="the figure")
    parser.add_argument(
        "--view", action="store_true", help="replay the runs in MuJoCo's viewer (needs a display)"
    )
    args = parser.parse_args()

    # The PA10 along its workpiece, with a sphere on the hand's path: the kinematic arm
    # passes through it; in MuJoCo the forearm hits it.
    base = ap.scenario("straight")
    sphere = ap.Sphere(center=(0.40, 0.05, 0.56), radius=0.05)
    scene = ap.Scene([*base.scene.primitives, sphere], rho=base.scene.rho)
    sc = ap.Scenario("through", base.robot, scene, base.path, base.q0, base.duration_s)

    # plant="mujoco": the robot's URDF and the scene's primitives in MuJoCo, the joints under
    # PD servos tracking the integrated command at servo_rate_hz (MuJoCo's timestep). The
    # controller still sees only measured angles; the run records MuJoCo's q, q' and torques.
    runs = {}
    for label, plant, safety in (("kinematic", "kinematic", False), ("mujoco", "mujoco", False),
                                 ("mujoco + safety", "mujoco", True)):  # fmt: skip
        run = ap.simulate(sc, controller=args.controller, plant=plant, safety=safety,
                          duration_s=args.duration_s)  # fmt: skip
        runs[label] = run
        err = np.linalg.norm(run.r - run.r_d, axis=1)
        line = f"{label:<16} RMS hand error {np.sqrt(np.mean(err**2)) * 1e3:7.2f} mm"
        if plant == "mujoco":
            res = run.resolved  # what MuJoCo saw: its own contact list and geom distances
            d_mm = res["mujoco_min_distance_m"] * 1e3
            line += (f", MuJoCo contacts in {res['mujoco_contacts']} of {res['mujoco_steps']}"
                     f" steps, min distance {d_mm:.1f} mm")  # fmt: skip
        print(line)
    contacts = [runs[k].resolved["mujoco_contacts"] for k in ("mujoco", "mujoco + safety")]
    print(f"MuJoCo {runs['mujoco'].resolved['mujoco_version']}: {contacts[0]} contact steps "
          f"without the safety layer, {contacts[1]} with the safety layer")  # fmt: skip

    # One figure: the hand error of each run, and the shoulder torque MuJoCo applied.
    matplotlib.use("Agg")  # a file, no window
    import matplotlib.pyplot as plt

    fig, (ax_err, ax_tau) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for color, (label, run) in zip(("C0", "C1", "C2"), runs.items(), strict=True):
        ax_err.plot(run.t, np.linalg.norm(run.r - run.r_d, axis=1) * 1e3, color, label=label)
        if run.tau is not None:  # the kinematic plant has no torques
            ax_tau.plot(run.t, run.tau[:, 1], color, label=label)
    effort = sc.robot.model.effortLimit[1]
    ax_tau.axhline(-effort, color="k", lw=0.8, ls=":", label="effort limit")
    ax_err.set(ylabel="hand error [mm]", title=f"{args.controller} on the through-obstacle scene")
    ax_tau.set(xlabel="t [s]", ylabel="S2 torque [N m]")
    ax_err.legend()
    ax_tau.legend()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    print(f"wrote {out}")

    # MuJoCo's passive viewer replays the MuJoCo runs' q (the model the plant simulated).
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if args.view and not display:
        print("--view: no display (DISPLAY / WAYLAND_DISPLAY unset); viewer skipped")
    elif args.view:
        import mujoco
        import mujoco.viewer

        from amsip_pin.sim.mujoco_plant import build_mujoco_model

        mj = build_mujoco_model(sc.robot, sc.scene, 1.0 / runs["mujoco"].settings["servo_rate_hz"])
        data = mujoco.MjData(mj.model)
        with mujoco.viewer.launch_passive(mj.model, data) as viewer:
            for label in ("mujoco", "mujoco + safety"):
                print(f"viewer: {label}")
                run = runs[label]
                for q in run.q:
                    if not viewer.is_running():
                        break
                    data.qpos[mj.qpos] = q
                    mujoco.mj_forward(mj.model, data)
                    viewer.sync()
                    time.sleep(run.settings["h_s"])  # real time
