"""Run files: a simulation's record saved as NPZ (no pickle) with embedded JSON metadata.

A run file is a ZIP of ``.npy`` arrays (readable by ``numpy.load(..., allow_pickle=False)``)
plus ``metadata.json`` (package and dependency versions, seed, every setting). Entries carry
a fixed timestamp, so the same run gives a bit-identical file. Files are written to a
temporary file in the target folder and renamed, so nothing half-written is ever left.

Format versions: ``amsip_pin.run/3`` (written) adds the whole-body distances ``clearance``
and ``self_clearance`` to the optional arrays; ``amsip_pin.run/2`` added optional arrays
(`OPTIONAL_ARRAYS`, e.g. joint velocities and torques of a dynamic plant) and the run's
resolved values (`Run.resolved`); ``settings`` is exactly `SimSettings.to_dict()`.
Version-1 files (required arrays only, resolved values inside ``settings``) and version-2
files still load (their runs have no whole-body distances: None).
"""

from __future__ import annotations

import io
import json
import os
import tempfile
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import RunFileError

#: Arrays every run records, with their shapes.
RUN_ARRAYS = {
    "t": "(T,) [s]",
    "q": "(T, n) true joint angles [rad]",
    "q_meas": "(T, n) measured joint angles [rad]",
    "q_pred": "(T, p, n) q_hat(t_k + i t~) predicted at t_k [rad]",
    "q_tilde": "(T, p, n) imaginary manipulator q~_d(t_k + i t~) [rad]",
    "r": "(T, m) true hand position [m] (the linear task axes)",
    "r_d": "(T, m) desired hand position [m] (the linear task axes)",
    "amsi": "(T,) AMSI of the true configuration",
    "amsip": "(T,) AMSIP of the true configuration",
    "dist": "(T, k) link-segment clearances to the scene [m]",
}
#: Arrays a run may record (a plant that has them), with their shapes.
OPTIONAL_ARRAYS = {
    "v": "(T, n) joint velocities [rad/s] (kinematic plant: the commanded q'_d(t_k))",
    "tau": "(T, n) joint torques [N m]",
    "R": "(T, 3, 3) true hand rotation, world (a task with angular axes)",
    "R_d": "(T, 3, 3) desired hand rotation, world (a task with angular axes)",
    "clearance": "(T,) smallest signed whole-body distance to any obstacle [m] (inf: none)",
    "self_clearance": "(T,) smallest signed distance between allowed self pairs [m]",
    "obstacle_offsets": "(T, k, 3) each primitive's displacement from its t = 0 place [m] "
    "(a scene that moves, `ap.Moving`)",
}
#: The run-file format written; `load_run` reads every format of FORMATS.
FORMAT = "amsip_pin.run/3"
#: Version 1 had the required arrays only and no `resolved` metadata; version 2 no
#: whole-body distances.
FORMATS = ("amsip_pin.run/1", "amsip_pin.run/2", FORMAT)
#: What version-1 files recorded in `settings` that version 2 records in `Run.resolved`.
_V1_RESOLVED = ("robot", "K_v", "duration_s", "weights", "mask", "link_frames", "hand_frame")
_FIXED_DATE = (1980, 1, 1, 0, 0, 0)


@dataclass(frozen=True, eq=False)
class Run:
    """The record of one simulation (`RUN_ARRAYS`). Arrays are indexed by control step k.

    ``q_pred[k, i]`` is the prediction of q(t_k + (i+1) t~) made at t_k from q_meas[k],
    q_meas[k-1] (and q_meas[k-2]); ``q_tilde[k, i]`` is the GA's best shape for that time.
    ``dist`` is the paper's link-segment clearance (eq 5's d_i, clipped at 0); ``clearance``
    and ``self_clearance`` are of the robot's collision geometry (`Robot.collision`), signed.
    """

    t: np.ndarray
    q: np.ndarray
    q_meas: np.ndarray
    q_pred: np.ndarray
    q_tilde: np.ndarray
    r: np.ndarray
    r_d: np.ndarray
    amsi: np.ndarray
    amsip: np.ndarray
    dist: np.ndarray
    settings: dict = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)
    v: np.ndarray | None = None
    tau: np.ndarray | None = None
    R: np.ndarray | None = None
    R_d: np.ndarray | None = None
    clearance: np.ndarray | None = None
    self_clearance: np.ndarray | None = None
    obstacle_offsets: np.ndarray | None = None

    def arrays(self) -> dict[str, np.ndarray]:
        """Every recorded array: the required ones, then the optional ones present."""
        out = {name: getattr(self, name) for name in RUN_ARRAYS}
        out.update({n: getattr(self, n) for n in OPTIONAL_ARRAYS if getattr(self, n) is not None})
        return out

    @property
    def resolved(self) -> dict:
        """The values the run resolved from its settings and scenario: robot, K_v,
        duration_s (the simulated time), n_steps, weights (normalised), mask, link_frames,
        hand_frame, uses_plan, uses_prediction (from `settings` for version-1 files)."""
        if "resolved" in self.metadata:
            return self.metadata["resolved"]
        return {k: self.settings[k] for k in _V1_RESOLVED if k in self.settings}

    def save(self, path: str | os.PathLike) -> Path:
        """Write the run file atomically (temp file in the same folder, then rename)."""
        path = _as_path(path)
        meta = {"format": FORMAT, "settings": self.settings, **self.metadata}
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for name, arr in self.arrays().items():
                info = zipfile.ZipInfo(f"{name}.npy", date_time=_FIXED_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                b = io.BytesIO()
                np.lib.format.write_array(b, np.ascontiguousarray(arr), allow_pickle=False)
                zf.writestr(info, b.getvalue())
            info = zipfile.ZipInfo("metadata.json", date_time=_FIXED_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, json.dumps(meta, indent=1, sort_keys=True, default=_jsonable))
        atomic_write_bytes(path, buf.getvalue())
        return path


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` to `path` via a temporary file in the same folder and a rename."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise RunFileError(f"cannot write {path}: folder {folder} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise RunFileError(f"cannot write {path}: {exc.strerror}") from exc
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 -> the usual permissions of a new file
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise RunFileError(f"cannot write {path}: {exc.strerror or exc}") from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def ensure_folder(path: str | os.PathLike) -> Path:
    """Create the output folder `path` (and its parents); `RunFileError` if impossible."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunFileError(
            f"cannot create the output folder {path}: {exc.strerror or exc}"
        ) from exc
    return path


def save_figure(fig: Any, path: str | os.PathLike, dpi: int = 110) -> Path:
    """Write a matplotlib figure as PNG atomically, and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def _as_path(path) -> Path:
    if not isinstance(path, str | os.PathLike) or not str(path):
        raise RunFileError(f"a run file path must be a non-empty str or os.PathLike, got {path!r}")
    return Path(path)


def load_run(path: str | os.PathLike) -> Run:
    """Read a run file written by `Run.save` (no pickle)."""
    path = _as_path(path)
    if not path.is_file():
        raise RunFileError(f"run file not found: {path}")
    if path.stat().st_size == 0:
        raise RunFileError(f"{path} is not an amsip_pin run file: the file is empty")
    try:
        # one handle, closed here whatever fails (np.load(path) leaks its own on a bad zip)
        with open(path, "rb") as f, np.load(f, allow_pickle=False) as npz, zipfile.ZipFile(f) as zf:
            arrays = {name: npz[name] for name in RUN_ARRAYS}
            arrays.update({name: npz[name] for name in OPTIONAL_ARRAYS if name in npz.files})
            meta = json.loads(zf.read("metadata.json"))
    except (
        KeyError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, OSError,
        NotImplementedError,
    ) as exc:  # fmt: skip
        # EOFError: an empty or cut .npy member (or file); zlib.error: damaged compressed
        # data; NotImplementedError: a damaged member header naming another compression
        raise RunFileError(f"{path} is not an amsip_pin run file: {exc}") from exc
    if not isinstance(meta, dict) or not isinstance(meta.get("settings", {}), dict):
        raise RunFileError(
            f"{path} is not an amsip_pin run file: metadata.json is not an object with settings"
        )
    fmt = meta.pop("format", None)
    if fmt not in FORMATS:
        raise RunFileError(
            f"{path} has run-file format {fmt!r}; this amsip_pin reads {' | '.join(FORMATS)}"
        )
    settings = meta.pop("settings", {})
    return Run(**arrays, settings=settings, metadata=meta)


def versions() -> dict[str, str]:
    """Versions of amsip_pin and its main dependencies (for run metadata)."""
    from importlib import metadata as md

    out = {}
    for dist in (
        "amsip_pin",
        "pin",
        "numpy",
        "numba",
        "example-robot-data",
        "meshcat",
        "matplotlib",
    ):
        try:
            out[dist] = md.version(dist)
        except md.PackageNotFoundError:
            out[dist] = "not installed"
    import platform

    out["python"] = platform.python_version()
    return out
