"""Every file reader given a bad file raises its AmsipError: empty, truncated, bytes flipped,
garbage, foreign JSON, arrays of the wrong kind. Readers: `ap.load_run` (RunFileError), a
URDF for `ap.load_robot` (RobotLoadError), a sweep spec (`load_spec`), a results table
(`read_rows`, `ResultsTable`) and a sweep folder for `sweep_report` (SweepError).

Budget as in test_properties: derandomized, no example database, bounded examples."""

from __future__ import annotations

import io
import json
import os
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import amsip_pin as ap
from amsip_pin.apps.sweeps import ResultsTable, load_spec, read_rows
from amsip_pin.apps.sweeps.report import sweep_report
from amsip_pin.apps.sweeps.runner import run_row
from amsip_pin.kinematics.robot import planar_urdf
from amsip_pin.results import RUN_ARRAYS

SCALE = int(os.environ.get("AMSIP_HYPOTHESIS_SCALE", "1"))
#: A reader that leaves a file open on a bad file fails (the ResourceWarning at collection).
pytestmark = pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")


def budget(examples: int) -> settings:
    return settings(
        max_examples=examples * SCALE,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )


SPEC_TOML = b'[fixed]\nscenario = "planar"\nduration_s = 0.3\n[grid]\nseed = [0, 1]\n'


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> dict[str, bytes]:
    """The bytes of a valid file of each kind."""
    tmp = tmp_path_factory.mktemp("good")
    run = ap.simulate(ap.scenario("planar"), controller="multi-preview", duration_s=0.3)
    table = ResultsTable(tmp / "results.parquet")
    table.add(run_row(ap.SimSettings(scenario="planar", duration_s=0.3).to_dict()))
    table.flush()
    return {
        "run": run.save(tmp / "run.npz").read_bytes(),
        "urdf": planar_urdf((0.3, 0.2, 0.1)).encode(),
        "spec": SPEC_TOML,
        "table": (tmp / "results.parquet").read_bytes(),
    }


def _read(kind: str, path: Path):
    if kind == "run":
        return ap.load_run(path)
    if kind == "urdf":
        return ap.load_robot(path, link_frames=["link1_tip"], hand_frame="hand")
    if kind == "spec":
        return load_spec(path)
    if kind == "table":
        rows = read_rows(path)
        ResultsTable(path)
        return rows
    raise AssertionError(kind)


SUFFIX = {"run": ".npz", "urdf": ".urdf", "spec": ".toml", "table": ".parquet"}
ERROR = {
    "run": ap.RunFileError,
    "urdf": ap.RobotLoadError,
    "spec": ap.SweepError,
    "table": ap.SweepError,
}
KINDS = sorted(SUFFIX)


def _value_or_error(kind: str, data: bytes, tmp: Path):
    """Write `data`, read it back: a value, or None when the reader raised the kind's
    AmsipError; anything else (another exception, a warning) fails."""
    path = tmp / f"file{SUFFIX[kind]}"
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            return _read(kind, path)
        except ap.AmsipError as exc:
            assert isinstance(exc, ERROR[kind]), (type(exc), exc)
            assert str(exc)
            return None


@pytest.mark.parametrize("kind", KINDS)
def test_the_good_files_read(good, kind, tmp_path):
    assert _value_or_error(kind, good[kind], tmp_path) is not None


@pytest.mark.parametrize("kind", KINDS)
def test_an_empty_file_is_refused(kind, tmp_path):
    assert _value_or_error(kind, b"", tmp_path) is None


@pytest.mark.parametrize("kind", KINDS)
def test_a_folder_or_a_missing_file_is_refused(kind, tmp_path):
    folder = tmp_path / f"folder{SUFFIX[kind]}"
    folder.mkdir()
    for path in (folder, tmp_path / f"missing{SUFFIX[kind]}"):
        with pytest.raises(ERROR[kind]):
            _read(kind, path)


@pytest.mark.parametrize("kind", KINDS)
@budget(25)
@given(fraction=st.floats(0.0, 1.0, exclude_max=True))
def test_a_truncated_file_is_refused_or_reads(good, kind, tmp_path, fraction):
    data = good[kind]
    _value_or_error(kind, data[: int(fraction * len(data))], tmp_path)


@pytest.mark.parametrize("kind", KINDS)
@budget(25)
@given(flips=st.lists(st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(0, 255)),
                      min_size=1, max_size=8))  # fmt: skip
def test_flipped_bytes_are_refused_or_read(good, kind, tmp_path, flips):
    data = bytearray(good[kind])
    for where, byte in flips:
        data[int(where * len(data))] = byte
    _value_or_error(kind, bytes(data), tmp_path)


@pytest.mark.parametrize("kind", KINDS)
@budget(25)
@given(data=st.one_of(st.binary(max_size=300),
                      st.binary(max_size=60).map(lambda b: b"PK\x03\x04" + b),
                      st.binary(max_size=60).map(lambda b: b"PAR1" + b + b"PAR1"),
                      st.binary(max_size=60).map(lambda b: b"\x93NUMPY" + b),
                      st.text(max_size=80).map(str.encode)))  # fmt: skip
def test_garbage_is_refused(kind, tmp_path, data):
    _value_or_error(kind, data, tmp_path)


# ----- run files: a zip of .npy arrays and metadata.json -------------------------------------

JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner,
                                                                max_size=3),
    max_leaves=6,
)  # fmt: skip


def _rezip(good_run: bytes, replace: dict[str, bytes | None]) -> bytes:
    """The run file with members replaced (None: removed)."""
    src = zipfile.ZipFile(io.BytesIO(good_run))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        for name in src.namelist():
            if name not in replace:
                dst.writestr(name, src.read(name))
        for name, data in replace.items():
            if data is not None:
                dst.writestr(name, data)
    return out.getvalue()


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=True)
    return buf.getvalue()


@budget(40)
@given(meta=st.one_of(JSON_VALUES,
                      st.fixed_dictionaries({"format": st.sampled_from([1, "1", None]),
                                             "settings": JSON_VALUES})))  # fmt: skip
def test_run_file_with_any_metadata_json(good, tmp_path, meta):
    data = _rezip(good["run"], {"metadata.json": json.dumps(meta).encode()})
    _value_or_error("run", data, tmp_path)


@budget(40)
@given(
    name=st.sampled_from(sorted(RUN_ARRAYS)),
    array=st.one_of(
        st.none(),
        st.sampled_from([
            np.array([]), np.zeros((2, 2, 2)), np.array(["a", "b"]), np.array([1 + 2j]),
            np.array([np.nan]), np.array([None, 1], dtype=object), np.zeros(3, dtype=bool),
            np.arange(4).astype("datetime64[s]"), np.float64(1.0), np.zeros((1000, 7)),
        ]),
    ),
)  # fmt: skip
def test_run_file_with_a_missing_or_foreign_array(good, tmp_path, name, array):
    member = f"{name}.npy"
    data = _rezip(good["run"], {member: None if array is None else _npy(array)})
    _value_or_error("run", data, tmp_path)


def test_an_empty_run_file_is_a_run_file_error(tmp_path):
    """The input a new user tried: `ap.load_run` of an empty file (was a raw EOFError)."""
    path = tmp_path / "empty.npz"
    path.write_bytes(b"")
    with pytest.raises(ap.RunFileError, match="empty.npz is not an amsip_pin run file: the file"):
        ap.load_run(path)


@pytest.mark.parametrize("method", [1, 99])  # shrunk (zipfile has no codec), unknown
def test_a_member_of_another_compression_is_a_run_file_error(good, tmp_path, method):
    """Hypothesis found it: a flipped byte in a member's header names another compression
    method, and zipfile raised a raw NotImplementedError."""
    data = bytearray(good["run"])
    at = data.index(b"PK\x01\x02") + 10  # the first central directory entry's method field
    data[at : at + 2] = method.to_bytes(2, "little")
    path = tmp_path / "method.npz"
    path.write_bytes(bytes(data))
    with pytest.raises(ap.RunFileError, match="not an amsip_pin run file"):
        ap.load_run(path)


# ----- a sweep's folder for sweep_report ------------------------------------------------------


@budget(30)
@given(spec=st.one_of(JSON_VALUES.map(lambda v: json.dumps(v).encode()), st.binary(max_size=40)))
def test_sweep_report_with_any_spec_json(good, tmp_path, spec):
    (tmp_path / "results.parquet").write_bytes(good["table"])
    (tmp_path / "spec.json").write_bytes(spec)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            sweep_report(tmp_path)
        except ap.AmsipError as exc:
            assert isinstance(exc, ap.SweepError), (type(exc), exc)


def test_sweep_report_of_a_folder_without_a_table(tmp_path):
    with pytest.raises(ap.SweepError, match="results.parquet"):
        sweep_report(tmp_path)
