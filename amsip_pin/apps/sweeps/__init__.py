"""Parameter studies at scale: TOML specs (`spec`), one pure run per settings (`runner`),
Dask execution (`execute`), the Parquet results table (`table`) and reports (`report`)."""

from ..extras import require_extra

# Dask, pyarrow and pandas are the `sweep` extra: without them a clear error, not an ImportError
require_extra("sweep", "the parameter sweeps (amsip-pin sweep, sweep-report; ap.sweep)")

from .execute import SweepResult, describe, estimate_s, local_cluster, sweep  # noqa: E402
from .spec import MAX_RUNS_UNCONFIRMED, SweepSpec, load_spec, make_spec  # noqa: E402
from .table import METRICS, ResultsTable, read_rows  # noqa: E402

__all__ = [
    "MAX_RUNS_UNCONFIRMED",
    "METRICS",
    "ResultsTable",
    "SweepResult",
    "SweepSpec",
    "describe",
    "estimate_s",
    "load_spec",
    "local_cluster",
    "make_spec",
    "read_rows",
    "sweep",
]
