"""Aggregation over seeds and its formatting, shared by the studies."""

from __future__ import annotations

import numpy as np


def mean_std(metrics: list[dict[str, float]]) -> dict[str, dict[str, float]]:
    """Mean and standard deviation over runs (NaN entries ignored) of every metric."""
    out = {}
    for name in metrics[0]:
        vals = np.array([m[name] for m in metrics], float)
        out[name] = {"mean": float(np.nanmean(vals)), "std": float(np.nanstd(vals))}
    return out


def pm(d: dict | None, scale: float = 1.0, f: str = ".4f") -> str:
    """ "mean ± std" of a `mean_std` entry, scaled ("–" without one)."""
    return "–" if d is None else f"{d['mean'] * scale:{f}} ± {d['std'] * scale:{f}}"
