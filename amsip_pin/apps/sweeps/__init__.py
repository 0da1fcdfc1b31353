"""Parameter studies at scale: TOML specs (`spec`), one pure run per settings (`runner`),
Dask execution (`execute`), the Parquet results table (`table`) and reports (`report`)."""

from .execute import SweepResult, describe, estimate_s, local_cluster, sweep
from .spec import MAX_RUNS_UNCONFIRMED, SweepSpec, load_spec, make_spec
from .table import METRICS, ResultsTable, read_rows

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
