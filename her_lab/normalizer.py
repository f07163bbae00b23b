"""Running mean/std normalisation of observations and goals (HER paper: "crucial").

x_norm = clip((clip(x, +-obs_clip) - mean) / max(std, eps), +-norm_clip)
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch


class Normalizer:
    """Keeps sum, sum of squares and count of every sample seen; shape (dim,).

    ``std`` is what normalising divides by (at least ``eps``); ``raw_std`` is the spread of the
    data themselves, below ``eps`` for an input that hardly varies (a diagnostic, notebook 5).
    """

    def __init__(self, dim: int, eps: float = 0.01, clip: float = 5.0, obs_clip: float = 200.0):
        self.dim, self.eps, self.clip, self.obs_clip = dim, eps, clip, obs_clip
        self.sum = np.zeros(dim, dtype=np.float64)
        self.sumsq = np.zeros(dim, dtype=np.float64)
        self.count = 0
        self.mean = np.zeros(dim, dtype=np.float64)
        self.std = np.ones(dim, dtype=np.float64)
        self.raw_std = np.zeros(dim, dtype=np.float64)

    def update(self, x: np.ndarray) -> None:
        """Add samples of shape (..., dim) to the statistics."""
        x = np.clip(np.asarray(x, dtype=np.float64).reshape(-1, self.dim), -self.obs_clip, self.obs_clip)
        self.sum += x.sum(axis=0)
        self.sumsq += np.square(x).sum(axis=0)
        self.count += x.shape[0]
        self._recompute()
        bad = np.flatnonzero(~(np.isfinite(self.mean) & np.isfinite(self.std)))
        if bad.size:
            raise FloatingPointError(f"normaliser statistics became NaN or inf (dimensions {bad.tolist()}): "
                                     "the env returned NaN; check the observations")

    def normalize(self, x: np.ndarray) -> np.ndarray:
        """Shape-preserving; returns float32."""
        x = np.clip(x, -self.obs_clip, self.obs_clip)
        return np.clip((x - self.mean) / self.std, -self.clip, self.clip).astype(np.float32)

    def state_dict(self) -> dict[str, Any]:
        return {"sum": torch.from_numpy(self.sum.copy()), "sumsq": torch.from_numpy(self.sumsq.copy()),
                "count": self.count,
                "eps": self.eps, "clip": self.clip, "obs_clip": self.obs_clip}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.sum = np.asarray(state["sum"], dtype=np.float64).copy()
        self.sumsq = np.asarray(state["sumsq"], dtype=np.float64).copy()
        self.count = int(state["count"])
        self._recompute()

    def _recompute(self) -> None:
        """mean = sum / n, raw_std = sqrt(sumsq / n - mean^2), std = max(raw_std, eps); 0 and 1 before any sample."""
        if not self.count:
            self.mean, self.std, self.raw_std = np.zeros(self.dim), np.ones(self.dim), np.zeros(self.dim)
            return
        self.mean = self.sum / self.count
        self.raw_std = np.sqrt(np.maximum(self.sumsq / self.count - np.square(self.mean), 0.0))
        self.std = np.maximum(self.raw_std, self.eps)


class IdentityNormalizer(Normalizer):
    """The ablation "no normalisation": clips raw values only."""

    def normalize(self, x: np.ndarray) -> np.ndarray:
        return np.clip(x, -self.obs_clip, self.obs_clip).astype(np.float32)
