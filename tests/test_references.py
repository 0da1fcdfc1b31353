"""Results stay put: every case's run arrays against stored reference arrays.

Two checks per case, on one simulation:

1. **Tolerance** (every machine). The arrays in ``tests/data/references/runs.npz`` (recorded
   on the machine that ``machine.json`` describes: CPU, SIMD flags, OpenBLAS core, library
   versions) are compared within a tolerance derived from an error analysis (`tolerance`).
   Another CPU, BLAS kernel or libm changes the last bits of the sums and the products, never
   the mathematics, so this check holds across machines; a change of the mathematics by more
   than the tolerance (K_v scaled by 1 + 1e-6: 1e-6 relative) fails it. The GA-driven runs
   (multi-preview, predictive) are held to the same array tolerance, not to run statistics:
   a last-bit change could flip a near tie of the GA's choice, but the GA's fitness comes
   from the numba kernel (fastmath off: bit-identical with NUMBA_CPU_NAME=generic) on inputs
   that other BLAS kernels move by ~1e-15, so a flip needs two candidates within ~1e-15 of
   each other; under every kernel tried the GA chose the same (q_tilde within 1e-15). Run
   statistics (5 % on mean AMSIP) would not see a 1e-6 change of K_v. A flip would show as
   q_tilde far outside its tolerance from one step on.
2. **Bits** (machines with a recorded fingerprint). ``references/digests/<fingerprint>.json``
   holds SHA-256 digests of the arrays, keyed by a fingerprint of the machine and the library
   versions (`fingerprint`). When the running machine has such a file the arrays must match
   it bit for bit, so a refactor that changes results on the developer's machine (a reordered
   sum) fails there. Without a file the tolerance check still runs; nothing is skipped.

A change that must alter results records new references in a commit of its own that says
why (it writes the arrays, ``machine.json`` and this machine's digests)::

    python tests/test_references.py --write

and a developer adds the bit check for a machine with ``--record-digests``. Bit-identity by
construction is tested where it holds: the same process twice and two processes here; the
Controller's replay of `simulate` (tests/test_controller.py) and the lanes against the
one-row kernel (tests/test_lanes.py).
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.avoidance.body import GJK_TOLERANCE
from amsip_pin.kinematics.linalg import damping

REFERENCES = Path(__file__).parent / "data" / "references"
RUNS = REFERENCES / "runs.npz"
MACHINE = REFERENCES / "machine.json"
DIGESTS = REFERENCES / "digests"

#: merged into every case's keywords: the cases record the paper's unlimited laws (the
#: joint limits, `control.limits`, have cases of their own: `LIMITED`)
BASE: dict = dict(limits="none")
PA10_15 = dict(scenario_overrides=dict(robot="pa10", seed=0, index=15))
PANDA_7 = dict(scenario_overrides=dict(robot="panda", seed=0, index=7))

#: (scenario, keywords): every controller; straight, planar, curve; with and without noise;
#: the settings that reach the loop (form, gains, weights, mask, GA options).
CASES: dict[str, tuple[str, dict]] = {
    "straight-none": ("straight", dict(controller="none")),
    "straight-none-noise": ("straight", dict(controller="none", noise_std=0.03, seed=3)),
    "straight-gradient": ("straight", dict(controller="gradient")),
    "straight-multi-preview": ("straight", dict(controller="multi-preview")),
    "straight-multi-preview-noise": (
        "straight",
        dict(controller="multi-preview", noise_std=0.03, seed=1),
    ),
    "straight-predictive-1": ("straight", dict(controller="predictive", order=1)),
    "straight-predictive-2": ("straight", dict(controller="predictive", order=2)),
    "straight-predictive-1-noise": (
        "straight",
        dict(controller="predictive", order=1, noise_std=0.03, seed=2),
    ),
    "straight-predictive-2-exact": (
        "straight",
        dict(controller="predictive", order=2, prediction_form="exact"),
    ),
    "straight-predictive-1-options": (
        "straight",
        dict(
            controller="predictive",
            order=1,
            K_v=0.5,
            K_p=0.0,
            weights=[1.0, 2.0, 1.0],
            mask="auto",
            population=32,
            ga_options={"mutation_std": 0.05},
        ),
    ),
    "planar-none": ("planar", dict(controller="none")),
    "planar-multi-preview": ("planar", dict(controller="multi-preview", n_preview=2)),
    "planar-predictive-1": (
        "planar",
        dict(controller="predictive", order=1, h_s=0.06, preview_s=0.3),
    ),
    "planar-gradient-noise": (
        "planar",
        dict(controller="gradient", noise_std=0.01, seed=5, gradient_gain=20.0),
    ),
    "curve-none": ("curve", dict(controller="none")),
    "curve-multi-preview": ("curve", dict(controller="multi-preview")),
    "curve-predictive-2-noise": (
        "curve",
        dict(controller="predictive", order=2, noise_std=0.03, seed=4),
    ),
    # the second stage's blocks: the safety layer, the dynamic plant, the baselines
    # random scenes where the whole-body safety layer's QP binds within DURATION_S (7 and 4
    # solves; since the whole body, scene 6 of the PA10 no longer binds there: scene 15)
    "pa10-random15-none-safety": ("random", dict(controller="none", safety=True, **PA10_15)),
    "panda-random7-multi-preview-safety": (
        "random",
        dict(controller="multi-preview", safety=True, noise_std=0.01, seed=6, **PANDA_7),
    ),
    "straight-predictive-1-dynamic": (
        "straight",
        dict(controller="predictive", order=1, plant="dynamic"),
    ),
    "straight-none-dynamic-noise": (
        "straight",
        dict(controller="none", plant="dynamic", noise_std=0.01, seed=7),
    ),
    "straight-park": ("straight", dict(controller="park")),
    "straight-neo": ("straight", dict(controller="neo")),
    "panda-random7-neo-safety": ("random", dict(controller="neo", safety=True, **PANDA_7)),
    # the link-capsule law that "pink" was before its whole-body barrier (issue 29): the
    # arrays recorded for "pink" then, bit for bit
    "straight-pink": ("straight", dict(controller="pink-capsules")),
    # the fourth stage: the joint limits on (their default; BASE switches them off above):
    # the velocity scaling binds in 6 periods, a_max in 3, and with the safety layer's QP
    "straight-predictive-1-noise-limits": (
        "straight",
        dict(controller="predictive", order=1, noise_std=0.03, seed=2, limits="urdf"),
    ),
    "straight-gradient-a_max": ("straight", dict(controller="gradient", limits="urdf", a_max=2.0)),
    "panda-random7-multi-preview-safety-limits": (
        "random",
        dict(
            controller="multi-preview",
            safety=True,
            noise_std=0.01,
            seed=6,
            limits="urdf",
            **PANDA_7,
        ),
    ),  # fmt: skip
}
#: cases that need an optional extra, and the module that provides it
NEEDS = {"straight-pink": "pink"}
DURATION_S = 0.6

# ----- the error analysis ----------------------------------------------------------------

#: Unit roundoff of float64: fl(x op y) = (x op y)(1 + d), |d| <= U.
U = 2.0**-53
#: The arrays that difference or extrapolate configurations over h_s (`tolerance`).
DIFFERENCED = ("q_pred", "q_tilde", "v", "tau")
#: The whole-body clearances are coal's GJK distances: an iteration stopped at
#: GJK_TOLERANCE [m] from a warm start that depends on the process's history (the runs
#: before it), so they are held to that tolerance, absolute, where it exceeds the rounding
#: bound (seen: self_clearance 5.0e-12 m apart after other tests in the same process).
GJK_ARRAYS = ("clearance", "self_clearance")
#: Central-difference step of the gradient law (`control.laws.amsip_gradient`) [rad].
FD_STEP = 1e-6


def kappa_max(run: ap.Run) -> float:
    """Largest condition number of the damped Gram matrix J J^T + lambda^2 I along the run."""
    robot = ap.load_robot(run.resolved["robot"], hand_frame=run.resolved["hand_frame"])
    s = np.linalg.svd(robot.kinematics(run.q).J_hand, compute_uv=False)
    lam2 = damping(s[:, -1] ** 2)
    return float(((s[:, 0] ** 2 + lam2) / (s[:, -1] ** 2 + lam2)).max())


def tolerance(run: ap.Run, array: str, n: int, m: int) -> float:
    """Bound on |run - reference| / max|reference| of one array of a run (a closed loop).

    One control period rounds like the damped solve of `test_compiled_api.derived_bound`,
    c U kappa relative with c = 2n + 3m + 1, once per RK4 stage (4); two runs' independent
    errors (2): C = 8 (2n + 3m + 1) (PA10: 192). The loop's feedback is stable, so the state's
    error is the sum of the periods' errors, carried without growth: N periods add at most
    N C U kappa (linear in N). Factors on that, per array:

    - configurations differenced or extrapolated over h_s (q_pred, q_tilde; v and tau, a
      configuration's change over h_s): the extrapolation over the preview preview_s from
      samples h_s apart has coefficients summing to <= (1 + preview_s / h_s)^2 (order <= 2);
    - the gradient law: its central differences (step FD_STEP) divide AMSIP's rounding by
      the step, and the gain moves q by gradient_gain h_s |AMSIP| / FD_STEP of it per period.

    The other arrays (r, amsi, amsip, dist, clearances) are smooth functions of q whose
    rounding is within the same count.
    """
    s = run.settings
    C = 8 * (2 * n + 3 * m + 1)
    factor = (1.0 + s["preview_s"] / s["h_s"]) ** 2 if array in DIFFERENCED else 1.0
    if s["controller"] == "gradient":
        factor *= 1.0 + s["gradient_gain"] * s["h_s"] * float(np.max(run.amsip)) / FD_STEP
    return C * len(run.t) * kappa_max(run) * U * factor


# ----- cases, digests, fingerprints ------------------------------------------------------


def simulate_case(name: str) -> ap.Run:
    """The run of a case: BASE, then the case's keywords, for DURATION_S."""
    scenario, kw = CASES[name]
    return ap.simulate(scenario, duration_s=DURATION_S, **{**BASE, **kw})


def digest(a: np.ndarray) -> str:
    """SHA-256 of an array's bytes."""
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def run_digests(run: ap.Run) -> dict[str, str]:
    """The digests of every recorded array of a run but the GJK distances (`GJK_ARRAYS`:
    their last bits follow coal's warm start, i.e. the runs before in the process)."""
    return {k: digest(a) for k, a in sorted(run.arrays().items()) if k not in GJK_ARRAYS}


def _openblas_core() -> str:
    """The core type numpy's bundled OpenBLAS runs (OPENBLAS_CORETYPE overrides it)."""
    libs = Path(np.__file__).parent.parent / "numpy.libs"
    for lib in sorted(libs.glob("libscipy_openblas*.so*")):
        dll = ctypes.CDLL(str(lib))
        for fn in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename"):
            if hasattr(dll, fn):
                getattr(dll, fn).restype = ctypes.c_char_p
                return getattr(dll, fn)().decode()
    return "unknown"


def _cpu() -> tuple[str, list[str]]:
    """CPU model and the SIMD flags that change floating-point code paths."""
    model, flags = platform.processor() or platform.machine(), []
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        lines = cpuinfo.read_text().splitlines()
        model = next((ln.split(":", 1)[1].strip() for ln in lines if "model name" in ln), model)
        have = next((ln.split(":", 1)[1].split() for ln in lines if ln.startswith("flags")), [])
        flags = [f for f in ("sse4_2", "avx", "avx2", "fma", "avx512f") if f in have]
    return model, flags


def machine() -> dict:
    """What makes a run's last bits: the CPU, the kernels chosen, the libraries' versions."""
    import llvmlite.binding as llvm

    model, flags = _cpu()
    dists = ("numpy", "scipy", "pin", "coal", "numba", "llvmlite", "daqp", "proxsuite")
    versions = {d: metadata.version(d) for d in dists}
    try:
        versions["pin-pink"] = metadata.version("pin-pink")
    except metadata.PackageNotFoundError:
        versions["pin-pink"] = "not installed"
    return {
        "cpu": model,
        "simd": flags,
        "openblas_core": _openblas_core(),
        "numba_cpu": os.environ.get("NUMBA_CPU_NAME") or llvm.get_host_cpu_name(),
        "python": platform.python_version(),
        "versions": versions,
    }


def fingerprint(info: dict | None = None) -> str:
    """A short hash of `machine()`: the name of this machine's digest file."""
    text = json.dumps(machine() if info is None else info, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _recorded_digests() -> dict | None:
    """This machine's recorded digests, or None (no file for its fingerprint)."""
    path = DIGESTS / f"{fingerprint()}.json"
    return json.loads(path.read_text())["digests"] if path.exists() else None


# ----- the comparisons -------------------------------------------------------------------


def _reference(name: str) -> dict[str, np.ndarray]:
    with np.load(RUNS) as z:
        return {k.split("/", 1)[1]: z[k] for k in z.files if k.split("/", 1)[0] == name}


def _violations(run: ap.Run, ref: dict[str, np.ndarray]) -> dict[str, tuple[float, float]]:
    """{array: (relative error, tolerance)} of the arrays outside their tolerance."""
    robot = ap.load_robot(run.resolved["robot"], hand_frame=run.resolved["hand_frame"])
    out = {}
    for k, b in ref.items():
        a = run.arrays()[k]
        assert a.shape == b.shape, (k, a.shape, b.shape)
        assert np.array_equal(np.isnan(a), np.isnan(b)), k
        scale = max(float(np.nanmax(np.abs(b), initial=0.0)), 1e-300)
        err = float(np.nanmax(np.abs(a - b), initial=0.0)) / scale
        tol = tolerance(run, k, robot.nq, robot.m)
        if k in GJK_ARRAYS:  # coal's iterative distance: its stopping tolerance, absolute
            tol = max(tol, GJK_TOLERANCE / scale)
        if err > tol:
            out[k] = (err, tol)
    return out


def _check(name: str, run: ap.Run) -> None:
    """Every array of the run within `tolerance` of the reference (the GA-driven runs too)."""
    ref = _reference(name)
    assert set(run.arrays()) == set(ref), (sorted(run.arrays()), sorted(ref))
    assert np.array_equal(run.t, ref["t"])
    bad = _violations(run, ref)
    assert not bad, bad


@pytest.mark.parametrize("name", sorted(CASES))
def test_run_arrays_match_the_references(name):
    if name in NEEDS:
        pytest.importorskip(NEEDS[name])
    run = simulate_case(name)
    _check(name, run)
    recorded = _recorded_digests()
    if recorded is not None:  # a machine with recorded digests: bit for bit
        assert run_digests(run) == recorded[name]


def test_the_same_process_twice_is_bit_identical():
    for name in ("straight-none-noise", "straight-multi-preview"):
        assert run_digests(simulate_case(name)) == run_digests(simulate_case(name))


_CHILD = """
import json, sys
sys.path.insert(0, {tests!r})
import test_references as T
print(json.dumps({{n: T.run_digests(T.simulate_case(n)) for n in {names!r}}}))
"""


@pytest.mark.slow
def test_two_processes_are_bit_identical():
    names = ["straight-none-noise", "straight-predictive-1-noise"]
    code = _CHILD.format(tests=str(Path(__file__).parent), names=names)
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=True
    )
    child = json.loads(res.stdout.strip().splitlines()[-1])
    assert child == {n: run_digests(simulate_case(n)) for n in names}


def test_the_tolerance_fails_a_changed_gain():
    """K_v scaled by 1 + 1e-6 (a change of the mathematics) is outside the tolerance."""
    name = "straight-predictive-1"
    scenario, kw = CASES[name]
    K_v = simulate_case(name).resolved["K_v"] * (1.0 + 1e-6)
    changed = ap.simulate(scenario, duration_s=DURATION_S, **{**BASE, **kw, "K_v": K_v})
    assert _violations(changed, _reference(name))


def write(digests_only: bool) -> None:
    """Record the references (arrays, machine.json, digests) or this machine's digests only."""
    runs = {n: simulate_case(n) for n in sorted(CASES)}
    info = machine()
    if not digests_only:
        REFERENCES.mkdir(parents=True, exist_ok=True)
        arrays = {f"{n}/{k}": a for n, r in runs.items() for k, a in r.arrays().items()}
        np.savez_compressed(RUNS, **arrays)
        meta = {"command": "python tests/test_references.py --write", "duration_s": DURATION_S}
        MACHINE.write_text(json.dumps({**meta, "machine": info}, indent=1) + "\n")
    DIGESTS.mkdir(parents=True, exist_ok=True)
    path = DIGESTS / f"{fingerprint(info)}.json"
    record = {"machine": info, "digests": {n: run_digests(r) for n, r in runs.items()}}
    path.write_text(json.dumps(record, indent=1) + "\n")
    print(f"wrote {path}" if digests_only else f"wrote {RUNS}, {MACHINE} and {path}")


if __name__ == "__main__":
    if sys.argv[1:] not in (["--write"], ["--record-digests"]):
        sys.exit("usage: python tests/test_references.py --write | --record-digests")
    write(digests_only=sys.argv[1] == "--record-digests")
