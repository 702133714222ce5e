"""PCA for the PCA-DMP baseline (paper III-B): 5 principal components of the frames.

Fitted by numpy's SVD of the centred data matrix (no hand-written iterations).
"""

from __future__ import annotations

import numpy as np


class PCA:
    """Principal component analysis, scikit-learn style.

    fit(X) with X (n_samples, d); ``components_`` (k, d) orthonormal rows, ``mean_`` (d,),
    ``explained_variance_`` (k,), ``explained_variance_ratio_`` (k,).
    """

    def __init__(self, n_components: int = 5):
        self.n_components = int(n_components)

    def fit(self, x: np.ndarray) -> PCA:
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2:
            raise ValueError(f"PCA.fit expects (n_samples, d), got shape {x.shape}")
        if not 1 <= self.n_components <= min(x.shape):
            raise ValueError(
                f"n_components={self.n_components} must be in [1, {min(x.shape)}] for data of shape {x.shape}"
            )
        self.mean_ = x.mean(axis=0)
        _, singular, vt = np.linalg.svd(x - self.mean_, full_matrices=False)
        # Fix the sign of each component (largest |loading| positive) so results are
        # identical across LAPACK builds that return opposite-signed singular vectors.
        signs = np.sign(vt[np.arange(vt.shape[0]), np.abs(vt).argmax(axis=1)])
        vt = vt * signs[:, None]
        variance = singular**2 / max(x.shape[0] - 1, 1)
        self.components_ = vt[: self.n_components]
        self.explained_variance_ = variance[: self.n_components]
        self.explained_variance_ratio_ = self.explained_variance_ / variance.sum()
        return self

    def transform(self, x: np.ndarray) -> np.ndarray:
        """(..., d) → (..., k)."""
        return (np.asarray(x) - self.mean_) @ self.components_.T

    def inverse_transform(self, scores: np.ndarray) -> np.ndarray:
        """(..., k) → (..., d)."""
        return np.asarray(scores) @ self.components_ + self.mean_
