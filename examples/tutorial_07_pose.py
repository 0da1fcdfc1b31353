"""Tutorial 7: hold the tool's orientation, the hand's pose as the task (task axes 0-5)."""

if __name__ == "__main__":
    import argparse

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    import pinocchio as pin

    import amsip_pin as ap
    from amsip_pin.sim.metrics import orientation_errors

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scene", type=int, default=2, help="random Panda scene (default 2)")
    parser.add_argument("--duration-s", type=float, default=None, help="simulated time [s]")
    parser.add_argument("--out", default="tutorial_07_pose.png", help="the figure")
    args = parser.parse_args()

    # 1. The same random scene twice: the hand's position as the task, and its pose (the
    #    path then holds the hand's rotation at q0; `random_scenes(..., task="pose")`).
    position = ap.random_scenes(args.scene + 1, robot="panda", seed=0)[args.scene]
    pose = ap.random_scenes(args.scene + 1, robot="panda", seed=0, task="pose")[args.scene]
    print(f"task axes {pose.robot.task_axes}: m = {pose.robot.m} of n = {pose.robot.nq} joints")
    print(
        f"generic ranks: position {position.robot.generic_ranks}, pose {pose.robot.generic_ranks}"
    )

    # 2. Run both with and without Multi-Preview control. A path with orientation gives the
    #    task vector (position, R_d) and the twist (v_d, omega_d); path.pose(t) is a pin.SE3.
    runs = {}
    for sc in (position, pose):
        for controller in ("none", "multi-preview"):
            run = ap.simulate(sc, controller=controller, duration_s=args.duration_s)
            runs[(sc.robot.m, controller)] = run

    # 3. The hand's rotation judged from run.q: with the position task nothing holds it.
    R0 = pose.path.pose(0.0).rotation
    data = position.robot.model.createData()
    fid = position.robot.hand_frame_id
    turns = {}
    for (m, controller), run in runs.items():
        turn = []
        for q in run.q:
            pin.framesForwardKinematics(position.robot.model, data, q)
            turn.append(np.linalg.norm(pin.log3(R0 @ data.oMf[fid].rotation.T)))
        turns[(m, controller)] = np.array(turn)
        task = "pose" if m == 6 else "position"
        print(
            f"{task:8s} {controller:13s}: hand turned up to {np.degrees(max(turn)):6.2f} deg, "
            f"position error {np.abs(run.r - run.r_d).max() * 1e3:.3f} mm, "
            f"mean AMSIP {run.amsip.mean():.4f}, min clearance {run.dist.min() * 1e3:.1f} mm"
        )
    err = orientation_errors(runs[(6, "multi-preview")])
    print(f"pose + multi-preview: orientation error at most {err.max() * 1e3:.4f} mrad")

    # 4. One figure: how far the hand turns under each task and law.
    fig, ax = plt.subplots(figsize=(6, 3.2))
    for (m, controller), run in runs.items():
        style = "-" if controller == "multi-preview" else "--"
        label = f"{'pose' if m == 6 else 'position'} task, {controller}"
        ax.plot(run.t, np.degrees(turns[(m, controller)]), style, label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("hand rotation from R_d [deg]")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
