"""A first program: AMSI and AMSIP of the PA10, then a run of predictive control."""

import numpy as np

import amsip_pin as ap

robot = ap.load_robot("pa10")  # also "planar4", "panda", or a URDF path
q = robot.random_q(np.random.default_rng(0), 1000)  # (P, n) [rad]: batch-first
scene = ap.Scene([ap.Box(center=(0.6, 0.0, 0.2), size=(0.3, 0.4, 0.4))], rho=0.10)
print("AMSI median", np.median(ap.amsi(robot, q)))  # sum_i w_i (eqs 4-6)
print("AMSIP median", np.median(ap.amsip(robot, q, scene)))  # sum_i w_i phi(d_i)

# One settings object per run, validated at construction (a bad value: ap.SettingError).
settings = ap.SimSettings(scenario="straight", controller="predictive", order=1,
                          predictor="kalman", noise_std=0.03, duration_s=4.0)  # fmt: skip
run = ap.simulate(settings)  # the paper's Fig. 3: measure, predict, plan, control, RK4
print(f"mean AMSIP {run.amsip.mean():.4f}, min clearance {run.dist.min() * 1e3:.1f} mm")
print("resolved by the run:", {k: run.resolved[k] for k in ("K_v", "n_steps")})
run.save("first_run.npz")  # NPZ + JSON; ap.load_run("first_run.npz") reads it back
assert ap.load_run("first_run.npz").settings == settings.to_dict()
