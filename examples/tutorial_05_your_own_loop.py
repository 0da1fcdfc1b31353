"""Tutorial 5: ap.Controller in your own fixed-rate, zero-order-hold loop, as a driver runs it."""

import argparse
import time

import numpy as np

import amsip_pin as ap

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="straight", help="a scenario name")
    parser.add_argument("--controller", default="predictive", help="a registered controller")
    parser.add_argument("--duration-s", type=float, default=6.0, help="how long to run [s]")
    parser.add_argument("--noise-std", type=float, default=0.001, help="sensor noise [rad]")
    parser.add_argument("--accel-limit", type=float, default=20.0, help="rate limit [rad/s^2]")
    parser.add_argument("--real-time", action="store_true", help="sleep to the period's clock")
    parser.add_argument("--out", default="tutorial_05_hand_error.png", help="the figure")
    args = parser.parse_args()

    # One controller: the predictive law with a Kalman predictor, the GA and the safety layer.
    ctrl = ap.Controller(
        args.scenario, controller=args.controller, predictor="kalman", order=1, safety=True
    )
    robot, path, h = ctrl.robot, ctrl.path, ctrl.h
    v_max = ap.control.safety.velocity_limits(robot)  # the URDF's joint velocity limits

    # "The robot": here a simulated arm that holds each command over the period (a
    # zero-order hold) and a noisy encoder; on hardware these two lines are your driver's.
    rng = np.random.default_rng(0)
    q = ctrl.scenario.q0.copy()

    def read_encoders() -> np.ndarray:
        return q + rng.normal(0.0, args.noise_std, robot.nq)  # [rad]

    ctrl.reset(q0=q, t0=0.0)
    applied = np.zeros(robot.nq)
    steps = int(round(args.duration_s / h))
    t_log, err_log, lat = np.zeros(steps), np.zeros(steps), np.zeros(steps)
    start = time.perf_counter()
    for k in range(steps):
        t = k * h
        q_meas = read_encoders()
        tic = time.perf_counter()
        qd = ctrl.step(q_meas, t, applied=applied)  # [rad/s] for [t, t + h)
        lat[k] = time.perf_counter() - tic
        # a rate limiter between the controller and the drive: velocity and acceleration
        dv = np.clip(qd - applied, -args.accel_limit * h, args.accel_limit * h)
        applied = np.clip(applied + dv, -v_max, v_max)
        t_log[k] = t
        err_log[k] = np.linalg.norm(robot.hand_position(q) - path(t)[0])
        q = q + h * applied  # the arm moves at the held velocity over the period
        if args.real_time:  # a fixed-rate loop: wait for the next period's slot
            time.sleep(max(0.0, start + (k + 1) * h - time.perf_counter()))

    rms = float(np.sqrt(np.mean(err_log**2)))
    print(f"{steps} periods of h = {h * 1e3:.0f} ms, {args.controller} + GA + safety")
    print(f"RMS hand error {rms * 1e3:.3f} mm, max {err_log.max() * 1e3:.3f} mm")
    print(
        f"step latency p50 {np.median(lat) * 1e3:.3f} ms, p99 {np.quantile(lat, 0.99) * 1e3:.3f} ms"
    )

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3))
    ax.plot(t_log, err_log * 1e3)
    ax.set(xlabel="t [s]", ylabel="|r - r_d| [mm]", title="Hand error in your own loop")
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")
