"""One function per paper figure (figs 4 and 6-22, `FIGURES`), sharing simulated runs through
a cache.

Every figure function takes a `RunCache` and an output folder and writes ``figNN.png``.
Runs are memoised by their settings, so `amsip-pin reproduce` simulates each setting once
(figures 8-13 and 14-16 share theirs).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...control import law_class  # noqa: E402
from ...exceptions import SettingError  # noqa: E402
from ...kinematics._compiled import serial_process  # noqa: E402
from ...results import Run, ensure_folder, save_figure  # noqa: E402
from ...scenarios import scenario  # noqa: E402
from ...sim import simulate  # noqa: E402
from ...sim.settings import SimSettings  # noqa: E402

#: The paper's settings (section V).
H_S = 0.03
PREVIEWS_S = (0.9, 0.6, 0.3)
NOISE_HS = (0.06, 0.03, 0.015)
NOISE_STD = 0.03
NOISE_PREVIEW_S = 0.3


#: The paper's laws are unlimited (its eqs 1, 7-9): the figures and claims run them so.
PAPER_LIMITS = "none"


class RunCache:
    """Memoised `simulate` calls keyed by `SimSettings.key()`; the runs' `limits` default to
    the paper's (`PAPER_LIMITS`)."""

    def __init__(self) -> None:
        self._runs: dict[str, Run] = {}
        self._warmed = False

    @staticmethod
    def _key(scenario_name: str, settings: dict) -> str:
        return _settings(scenario_name, settings).key()

    def get(self, scenario_name: str = "straight", **settings) -> Run:
        key = self._key(scenario_name, settings)
        if key not in self._runs:
            self._runs[key] = _simulate_spec(scenario_name, settings)
        return self._runs[key]

    def __len__(self) -> int:
        return len(self._runs)

    def warm(self, specs, jobs: int = 1) -> int:
        """Simulate the first run of `specs` that uses the GA, alone, so that the kernels
        compile once into numba's on-disk cache before anything is timed or forked: in this
        process with one job, else in one spawned process (this process must not run a
        parallel kernel itself before forking: OpenMP does not survive fork()). Returns the
        runs it simulated (0 or 1; 0 once it has run)."""
        if self._warmed:
            return 0
        self._warmed = True
        todo = [(name, s) for name, s in specs if self._key(name, s) not in self._runs]
        first = next(
            (p for p in todo if law_class(p[1].get("controller", "predictive")).uses_plan), None
        )
        if first is None:
            return 0
        name, s = first
        if jobs <= 1:
            self.get(name, **s)
            return 1
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        from ..._kernel.jit import notice_shown

        with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
            run, printed = pool.submit(_simulate_noting, name, s).result()
        self._runs[self._key(name, s)] = run
        if printed:  # that child printed the compile notice: the run prints it once
            notice_shown()
        return 1

    def prefill(self, specs, jobs: int = 1, on_done: Callable[[], None] | None = None) -> None:
        """Simulate every (scenario name, settings) of `specs`, in `jobs` processes (after
        `warm`, so that the workers load the kernels compiled once)."""
        for _ in range(self.warm(specs, jobs)):
            if on_done:
                on_done()
        todo = [(name, s) for name, s in specs if self._key(name, s) not in self._runs]
        if jobs <= 1:
            for name, s in todo:
                self.get(name, **s)
                if on_done:
                    on_done()
            return
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        method = "fork" if _forkable() else "spawn"
        # One process per core: the workers run the serial kernels only (`serial_process`);
        # forked workers share this process's imported pages, which keeps the peak memory low.
        with ProcessPoolExecutor(
            jobs, mp_context=mp.get_context(method), initializer=serial_process
        ) as pool:
            futures = [pool.submit(_simulate_spec, name, s) for name, s in todo]
            for (name, s), fut in zip(todo, futures, strict=True):
                self._runs[self._key(name, s)] = fut.result()
                if on_done:
                    on_done()


def _forkable() -> bool:
    """False once numba's OpenMP threads run in this process (fork() would abort)."""
    try:
        from numba.np.ufunc import parallel
    except ImportError:  # pragma: no cover - numba missing: nothing to protect
        return True
    return not getattr(parallel, "_is_initialized", False)


def _settings(name: str, settings: dict) -> SimSettings:
    return SimSettings(scenario=name, **{"limits": PAPER_LIMITS, **settings})


def _simulate_spec(name: str, settings: dict) -> Run:
    return simulate(_settings(name, settings))


def _simulate_noting(name: str, settings: dict) -> tuple[Run, bool]:
    """`_simulate_spec` in a child process, and whether it printed the compile notice."""
    from ..._kernel.jit import NOTICE

    return _simulate_spec(name, settings), NOTICE.printed


def paper_settings(
    order: int, preview_s: float = 0.3, h_s: float = H_S, noise_std: float = 0.0, seed: int = 0
) -> dict:
    """`simulate` settings of the paper's predictive runs (section V)."""
    return dict(
        controller="predictive",
        order=order,
        preview_s=preview_s,
        h_s=h_s,
        noise_std=noise_std,
        seed=seed,
    )


def paper_run(
    cache: RunCache,
    order: int,
    preview_s: float = 0.3,
    h_s: float = H_S,
    noise_std: float = 0.0,
    seed: int = 0,
) -> Run:
    """The predictive run of the paper's straight case with the given settings."""
    return cache.get("straight", **paper_settings(order, preview_s, h_s, noise_std, seed))


def _save(fig, out_dir: Path, number: int) -> Path:
    return save_figure(fig, Path(out_dir) / f"fig{number:02d}.png")


# ----- link-1 angle: actual vs predicted (figs 8-13, 17-22) -----------------------------------


def plot_link1(run: Run, title: str, ax=None, joint: int = 0, preview_points=None):
    """Actual angle of joint 1 and the predictions, each drawn at the time it predicts.

    `preview_points`: indices i - 1 of the predictions to draw (default: all; with noise
    only the first, whose spread is the paper's subject, and the y range is clipped to the
    0.5-99.5 % percentiles so the actual angle stays readable).
    """
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(7, 3.8))
    s = run.settings
    ax.plot(run.t, np.degrees(run.q[:, joint]), "k-", lw=2, label="actual $q_1(t)$")
    colors = ["tab:red", "tab:orange", "tab:olive"]
    noisy = s["noise_std"] > 0
    if preview_points is None:
        preview_points = (0,) if noisy else range(run.q_pred.shape[1])
    for i in preview_points:
        lead = (i + 1) * s["preview_s"]
        ax.plot(
            run.t + lead,
            np.degrees(run.q_pred[:, i, joint]),
            "-",
            lw=1.0,
            color=colors[i % 3],
            alpha=0.9 if i == 0 else 0.5,
            label=rf"predicted $\hat q_1(t)$, made {lead:.2f} s earlier",
        )
    if noisy:
        ax.plot(
            run.t,
            np.degrees(run.q_meas[:, joint]),
            ".",
            ms=2,
            color="grey",
            label="measured (noisy)",
        )
        shown = np.degrees(
            np.concatenate([run.q_pred[:, i, joint] for i in preview_points] + [run.q[:, joint]])
        )
        lo, hi = np.percentile(shown, [0.5, 99.5])
        pad = 0.05 * (hi - lo)
        ax.set_ylim(lo - pad, hi + pad)
    ax.set_xlim(0, run.t[-1])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("link 1 angle [deg]")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    if own:
        fig.tight_layout()
        return fig
    return ax


#: The settings each parametrised figure takes as keywords (and `example_main` as flags),
#: with the paper's values; filled by the figure factories below.
FIGURE_SETTINGS: dict[int, dict[str, float]] = {}


def _link1_figure(number: int, order: int, preview_s: float, h_s: float, noise_std: float):
    def make(
        cache: RunCache,
        out_dir: Path,
        preview_s: float = preview_s,
        h_s: float = h_s,
        noise_std: float = noise_std,
        seed: int = 0,
    ) -> Path:
        run = paper_run(cache, order, preview_s, h_s, noise_std, seed)
        noise = f", noise $\\sigma$ = {noise_std} rad" if noise_std else ""
        name = "first" if order == 1 else "second"
        fig = plot_link1(
            run,
            f"Fig. {number}: link-1 angle, actual and predicted, {name} "
            f"order\n($\\tilde t$ = {preview_s} s, h = {h_s} s{noise}, "
            f"K_v = {run.resolved['K_v']:.3g} /s)",
        )
        return _save(fig, out_dir, number)

    make.__doc__ = (
        f"Fig. {number}: link-1 angle, order {order}, preview {preview_s} s, "
        f"h = {h_s} s, noise {noise_std} rad."
    )
    FIGURE_SETTINGS[number] = dict(preview_s=preview_s, h_s=h_s, noise_std=noise_std, seed=0)
    return make


# ----- average AMSIP, order 1 vs order 2 (figs 14-16) ----------------------------------------


def _amsip_figure(number: int, preview_s: float):
    def make(cache: RunCache, out_dir: Path, preview_s: float = preview_s, seed: int = 0) -> Path:
        fig, ax = plt.subplots(figsize=(7, 3.8))
        for order, color in ((1, "tab:blue"), (2, "tab:red")):
            run = paper_run(cache, order, preview_s, seed=seed)
            ax.plot(
                run.t,
                run.amsip,
                color=color,
                label=f"order {order}: mean AMSIP {run.amsip.mean():.4f}",
            )
            ax.axhline(run.amsip.mean(), color=color, ls="--", lw=0.8)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("AMSIP")
        ax.set_title(
            f"Fig. {number}: AMSIP by first and second order prediction "
            f"($\\tilde t$ = {preview_s} s)",
            fontsize=10,
        )
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        return _save(fig, out_dir, number)

    make.__doc__ = f"Fig. {number}: AMSIP over time, order 1 vs 2, preview {preview_s} s."
    FIGURE_SETTINGS[number] = dict(preview_s=preview_s, seed=0)
    return make


# ----- fig 4: planar Multi-Preview -------------------------------------------------------------


def planar_self_motion_grid(robot, target, scene, n_grid: int = 121):
    """AMSIP over the self-motion of planar4 at a fixed hand target.

    Joints 1-2 on an n_grid x n_grid grid over [-pi, pi]; joints 3-4 by analytic 2-link IK
    (both elbow branches). Returns (q1 grid, q2 grid, AMSIP (n_grid, n_grid) best branch,
    configurations (n_grid, n_grid, 2, 4), AMSIP per branch (n_grid, n_grid, 2));
    unreachable cells are NaN.
    """
    from ...avoidance.scene import amsip

    L = [float(robot.model.jointPlacements[j].translation[0]) for j in range(2, 5)]
    L.append(float(robot.model.frames[robot.hand_frame_id].placement.translation[0]))
    l1, l2, l3, l4 = L
    g = np.linspace(-np.pi, np.pi, n_grid)
    Q1, Q2 = np.meshgrid(g, g, indexing="ij")
    p2 = np.stack(
        [l1 * np.cos(Q1) + l2 * np.cos(Q1 + Q2), l1 * np.sin(Q1) + l2 * np.sin(Q1 + Q2)], axis=-1
    )  # tip of link 2
    d = np.asarray(target)[:2] - p2
    c4 = (np.sum(d * d, axis=-1) - l3**2 - l4**2) / (2 * l3 * l4)
    ok = np.abs(c4) <= 1.0
    c4 = np.clip(c4, -1, 1)
    Qs, branch_vals = [], []
    for sign in (1.0, -1.0):
        q4 = sign * np.arccos(c4)
        phi = np.arctan2(d[..., 1], d[..., 0]) - np.arctan2(l4 * np.sin(q4), l3 + l4 * np.cos(q4))
        q3 = np.angle(np.exp(1j * (phi - Q1 - Q2)))
        Q = np.stack([Q1, Q2, q3, q4], axis=-1)
        v = np.asarray(amsip(robot, Q.reshape(-1, 4), scene)).reshape(Q1.shape)
        Qs.append(Q)
        branch_vals.append(np.where(ok, v, np.nan))
    vals = np.stack(branch_vals, axis=-1)
    return (
        g,
        g,
        np.nanmax(np.where(np.isnan(vals), -np.inf, vals), axis=-1),
        np.stack(Qs, axis=2),
        vals,
    )


def _draw_planar_arm(ax, robot, q, **kw):
    kin = robot.kinematics(q)
    pts = np.vstack([[0.0, 0.0], kin.r_links[0, :, :2], kin.r_hand[0, :2]])
    ax.plot(pts[:, 0], pts[:, 1], "-o", ms=3, **kw)


def _draw_scene_2d(ax, scene):
    from matplotlib.patches import Circle, Rectangle

    for i, p in enumerate(scene.primitives):
        color = "tab:brown" if i == 0 else "tab:gray"
        if hasattr(p, "size"):
            ax.add_patch(
                Rectangle(
                    (p.center[0] - p.size[0] / 2, p.center[1] - p.size[1] / 2),
                    p.size[0],
                    p.size[1],
                    color=color,
                    alpha=0.5,
                )
            )
        elif hasattr(p, "center"):
            ax.add_patch(Circle(p.center[:2], p.radius, color=color, alpha=0.5))


def fig04(cache: RunCache, out_dir: Path) -> Path:
    """Fig. 4: planar4 Multi-Preview: arm shapes, AMSIP over time, self-motion landscape."""
    from ...planning.ga import OneStepGA

    run = cache.get("planar", controller="multi-preview")
    sc = scenario("planar")
    robot = sc.robot
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8))
    ax = axes[0]
    _draw_scene_2d(ax, sc.scene)
    idx = np.linspace(0, len(run.t) - 1, 8).astype(int)
    for j, k in enumerate(idx):
        _draw_planar_arm(ax, robot, run.q[k], color=plt.cm.viridis(j / (len(idx) - 1)), lw=1.5)
    ax.plot(run.r_d[:, 0], run.r_d[:, 1], "r--", lw=1, label="desired path")
    ax.set_aspect("equal")
    ax.set_xlim(-0.2, 1.0)
    ax.set_ylim(-0.5, 0.7)
    ax.set_title("arm shapes along the path (dark -> light = time)", fontsize=10)
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(run.t, run.amsip, "tab:red", label="AMSIP (multi-preview)")
    none = cache.get("planar", controller="none")
    ax.plot(none.t, none.amsip, "tab:gray", label="AMSIP (none: pseudo-inverse only)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("AMSIP")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title("transition of AMSIP", fontsize=10)
    # landscape at the middle of the path, with a GA population on it
    k_mid = len(run.t) // 2
    target = run.r_d[k_mid]
    g1, g2, best, _, _ = planar_self_motion_grid(robot, target, sc.scene)
    ax = axes[2]
    im = ax.imshow(
        best.T, origin="lower", extent=[g1[0], g1[-1], g2[0], g2[-1]], aspect="auto", cmap="magma"
    )
    fig.colorbar(im, ax=ax, label="AMSIP (best IK branch)")
    ga = OneStepGA(robot, sc.scene, n_preview=1, population=64, seed=0, q0=run.q[k_mid])
    res = ga.solve(target, generations=15)
    ax.plot(res.population[:, 0], res.population[:, 1], "c.", ms=5, label="GA population")
    ax.plot(run.q[k_mid, 0], run.q[k_mid, 1], "w*", ms=12, label="actual arm")
    ax.plot(res.best_q[0], res.best_q[1], "g^", ms=9, label="GA best")
    ax.set_xlabel("$q_1$ [rad]")
    ax.set_ylabel("$q_2$ [rad]")
    ax.set_title(f"AMSIP over the self-motion at t = {run.t[k_mid]:.1f} s", fontsize=10)
    ax.legend(fontsize=7, loc="lower right")
    fig.suptitle("Fig. 4: 4-link planar manipulator under Multi-Preview Control", fontsize=11)
    fig.tight_layout()
    return _save(fig, out_dir, 4)


# ----- figs 6-7: PA10 scene ----------------------------------------------------------------------


def _box_faces(box):
    c, h = np.asarray(box.center), 0.5 * np.asarray(box.size)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    P = c + (corners * h) @ box.R.T
    faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    return [P[f] for f in faces]


def draw_scene_3d(ax, scene):
    """Draw a scene's primitives on a 3-D matplotlib axis."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for i, p in enumerate(scene.primitives):
        color = "tab:brown" if i == 0 else "tab:gray"
        if hasattr(p, "size"):
            ax.add_collection3d(
                Poly3DCollection(_box_faces(p), facecolor=color, alpha=0.35, edgecolor="k", lw=0.3)
            )
        elif hasattr(p, "height"):  # a cylinder: its wireframe, axis R[:, 2]
            u, z = np.mgrid[0 : 2 * np.pi : 16j, -0.5:0.5:5j]
            local = np.stack([p.radius * np.cos(u), p.radius * np.sin(u), p.height * z], -1)
            w = np.asarray(p.center) + local @ p.R.T
            ax.plot_wireframe(*w.transpose(2, 0, 1), color=color, lw=0.4)
        else:
            u, v = np.mgrid[0 : 2 * np.pi : 16j, 0 : np.pi : 9j]
            s = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], -1) * p.radius
            if hasattr(p, "center"):
                c = np.asarray(p.center)
                ax.plot_wireframe(*(c + s).transpose(2, 0, 1), color=color, lw=0.4)
            else:
                a, b = np.asarray(p.a), np.asarray(p.b)
                ax.plot(*np.stack([a, b]).T, color=color, lw=6, alpha=0.6)


def draw_pa10_3d(ax, robot, q, **kw):
    """Stick figure: base, first segment start (shoulder), link points, hand."""
    kin = robot.kinematics(q)
    pts = np.vstack([np.zeros(3), kin.seg_a[0, 0], kin.r_links[0], kin.r_hand[0]])
    ax.plot(*pts.T, "-o", ms=3, **kw)


def fig06(cache: RunCache, out_dir: Path) -> Path:
    """Fig. 6: outside appearance of the simulation: path, workpiece, PA10 shapes (3-D)."""
    run = paper_run(cache, 2)
    sc = scenario("straight")
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    draw_scene_3d(ax, sc.scene)
    ax.plot(*run.r_d.T, "r-", lw=2, label="target trajectory")
    idx = np.linspace(0, len(run.t) - 1, 5).astype(int)
    for j, k in enumerate(idx):
        draw_pa10_3d(ax, sc.robot, run.q[k], color=plt.cm.viridis(j / 4), lw=2)
    ax.set_xlim(-0.3, 0.8)
    ax.set_ylim(-0.55, 0.55)
    ax.set_zlim(0, 1.1)
    ax.set_box_aspect((1.1, 1.1, 1.1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=22, azim=-60)
    ax.set_title("Fig. 6: PA10 tracking the straight trajectory (predictive, order 2)", fontsize=10)
    ax.legend(fontsize=8)
    return _save(fig, out_dir, 6)


def fig07(cache: RunCache, out_dir: Path, browser: bool = True) -> Path:
    """Fig. 7: screen shot of the simulation, plus ``fig07.html``, the MeshCat replay.

    With `browser` the PNG is the MeshCat view rendered in headless Chromium (about 600 MB
    more memory while it runs); otherwise, or when no browser is available, a matplotlib
    close-up of the arm with its imaginary manipulators at mid-run.
    """
    run = paper_run(cache, 1)
    path = Path(out_dir) / "fig07.png"
    from .. import viz

    viz.export_html(run, Path(out_dir) / "fig07.html")
    note = "matplotlib view; `amsip-pin figure 7` renders the MeshCat view"
    if browser:
        try:
            return Path(viz.screenshot_png(run, path, t_s=run.t[len(run.t) // 2]))
        except Exception as exc:  # no browser on this machine: draw the matplotlib view
            note = f"no browser ({type(exc).__name__}): matplotlib view"
    sc = scenario("straight")
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    draw_scene_3d(ax, sc.scene)
    k = len(run.t) // 2
    draw_pa10_3d(ax, sc.robot, run.q[k], color="tab:blue", lw=3, label="arm q(t)")
    for i in range(run.q_tilde.shape[1]):
        draw_pa10_3d(
            ax,
            sc.robot,
            run.q_tilde[k, i],
            color="tab:green",
            lw=1,
            alpha=0.6,
            label=r"imaginary arms $\tilde q_d(t_i^*)$" if i == 0 else None,
        )
    ax.plot(*run.r_d.T, "r-", lw=2, label="target trajectory")
    ax.set_xlim(-0.2, 0.7)
    ax.set_ylim(-0.45, 0.45)
    ax.set_zlim(0, 1.0)
    ax.view_init(elev=15, azim=-30)
    ax.legend(fontsize=8)
    ax.set_title(
        f"Fig. 7: the arm and its imaginary manipulators at t = {run.t[k]:.1f} s "
        f"(predictive, order 1)\n({note}; replay: fig07.html)",
        fontsize=8,
    )
    return _save(fig, out_dir, 7)


# ----- registry ----------------------------------------------------------------------------------

FIGURES: dict[int, Callable[[RunCache, Path], Path]] = {4: fig04, 6: fig06, 7: fig07}
for _n, _p in zip((8, 9, 10), PREVIEWS_S, strict=True):
    FIGURES[_n] = _link1_figure(_n, 1, _p, H_S, 0.0)
for _n, _p in zip((11, 12, 13), PREVIEWS_S, strict=True):
    FIGURES[_n] = _link1_figure(_n, 2, _p, H_S, 0.0)
for _n, _p in zip((14, 15, 16), PREVIEWS_S, strict=True):
    FIGURES[_n] = _amsip_figure(_n, _p)
for _n, _h in zip((17, 18, 19), NOISE_HS, strict=True):
    FIGURES[_n] = _link1_figure(_n, 1, NOISE_PREVIEW_S, _h, NOISE_STD)
for _n, _h in zip((20, 21, 22), NOISE_HS, strict=True):
    FIGURES[_n] = _link1_figure(_n, 2, NOISE_PREVIEW_S, _h, NOISE_STD)


def make_figure(
    number: int,
    out_dir: str | Path = "results",
    cache: RunCache | None = None,
    browser: bool = True,
):
    """Write ``figNN.png`` of paper figure `number` into `out_dir`; returns its path.

    `browser`: figure 7 as the MeshCat view in headless Chromium (else matplotlib).
    """
    if number not in FIGURES:
        raise SettingError("figure", number, ", ".join(str(n) for n in FIGURES))
    out = Path(out_dir)
    out = ensure_folder(out)
    if number == 7:
        return fig07(cache or RunCache(), out, browser=browser)
    return FIGURES[number](cache or RunCache(), out)


def example_main(number: int, argv: list[str] | None = None) -> Path:
    """The command line of ``examples/figNN_*.py``: figure `number`, its settings as flags.

    Every figure takes ``--out DIR``; the link-1 figures also ``--preview-s``, ``--h-s``,
    ``--noise-std``, ``--seed``, and the AMSIP figures ``--preview-s``, ``--seed``, with the
    paper's values as defaults.
    """
    import argparse

    if number not in FIGURES:
        raise SettingError("figure", number, ", ".join(str(n) for n in FIGURES))
    make = FIGURES[number]
    defaults = FIGURE_SETTINGS.get(number, {})
    parser = argparse.ArgumentParser(description=(make.__doc__ or "").strip().splitlines()[0])
    parser.add_argument("--out", default="results", help="output folder (default: results)")
    for key, value in defaults.items():
        parser.add_argument(
            "--" + key.replace("_", "-"), type=type(value), default=value, help=f"default: {value}"
        )
    args = parser.parse_args(argv)
    out = Path(args.out)
    out = ensure_folder(out)
    path = make(RunCache(), out, **{key: getattr(args, key) for key in defaults})
    print(f"wrote {path}")
    return path
