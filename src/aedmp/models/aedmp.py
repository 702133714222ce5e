"""AE-DMP: a DMP layer in the latent space of the denoising autoencoder (paper II-C, eq. 9),
its sparse variant (II-D, eq. 10) and the non-integrated model (autoencoder, then DMP).

Notation
--------
x (B, T, d): B normalised demonstrations of T frames. y = h_θ(x̃) (B, T, k): their latent
trajectories (the encoder applied frame by frame). For demonstration i the DMP layer has
its own forcing weights w_i (k, K) — "one w for one demonstration" — and rolls out
ỹ_i from y_i(0) towards the goal g_i = y_i(T−1); z̃ = g_θ'(ỹ) decodes it.

Joint objective (eq. 9), summed over demonstrations and frames:
    Σ ‖x − z̃‖² + λ Σ ‖f_t − f_s‖² (+ η Σ ‖ỹ‖₁ for the sparse model, eq. 10)
where f_t are the forcing targets of y (eq. 7) and f_s = f(s; w) the forcing term (eq. 4).
The l1 penalty acts on the feature layer the decoder reads, the DMP layer's output ỹ (the
paper's Figs 3 and 7 show the features "after the DMP component"). Penalising the encoder
output y alone does not make the decoded features sparse: with a small λ the movement
moves into the unpenalised per-demonstration weights w, and ỹ stays dense (measured: at
η = 3 the encoder output collapsed while every unit of ỹ stayed active in both movements).
With λ = 0 (the ablation of Fig 4a) the encoder only reaches the loss through y(0) and g.
"""

from __future__ import annotations

import torch

from aedmp.models.autoencoder import TiedDenoisingAutoencoder
from aedmp.models.dmp_layer import LatentDMPLayer, LatentDMPModel
from aedmp.models.engine import AEDMP_TERMS
from aedmp.settings import DEFAULT_LAMBDA_FORCING


class AEDMP(LatentDMPModel):
    """The (pre-trained) tied denoising ``autoencoder`` with the DMP layer ``dmp`` (kernels,
    gains, forcing form, time grid) between encoder and decoder, one weight set for each of
    the ``n_demos`` training demonstrations (:class:`LatentDMPModel`); ``lambda_forcing``
    is λ of eq. 9, ``eta_sparse`` η of eq. 10 (0 → plain AE-DMP)."""

    def __init__(
        self,
        autoencoder: TiedDenoisingAutoencoder,
        n_demos: int,
        dmp: LatentDMPLayer,
        lambda_forcing: float = DEFAULT_LAMBDA_FORCING,
        eta_sparse: float = 0.0,
    ):
        super().__init__("autoencoder", autoencoder, n_demos, dmp, lambda_forcing)
        self.eta_sparse = float(eta_sparse)

    def latent_mean(self, x: torch.Tensor) -> torch.Tensor:
        """The encoder as at test time (no masking, W_1 scaled by 1 − p): y (B, T, k)."""
        was_training = self.autoencoder.training
        self.autoencoder.eval()
        y = self.autoencoder.encode(x)
        self.autoencoder.train(was_training)
        return y

    def latent(self, x: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Encoder output y (B, T, k); masking noise on the input in train mode."""
        if self.autoencoder.training:
            x = self.autoencoder.corrupt(x, generator)
        return self.autoencoder.encode(x)

    def forward(
        self, x: torch.Tensor, demo_index: torch.Tensor, generator: torch.Generator | None = None
    ):
        """Returns (z̃ (B,T,d), ỹ (B,T,k), y (B,T,k), f_t (B,T,k), f_s (B,T,k))."""
        y = self.latent(x, generator)
        y_rollout, f_target, f_fitted = self.dmp_outputs(y, demo_index)
        return self.autoencoder.decode(y_rollout), y_rollout, y, f_target, f_fitted

    def loss_terms_of(self, x: torch.Tensor, outputs: tuple) -> dict:
        """:meth:`loss_terms` from the outputs of :meth:`forward` on ``x``."""
        z, y_rollout, _, f_t, f_s = outputs
        n = x.shape[0]
        reconstruction = ((x - z) ** 2).sum() / n
        forcing = ((f_t - f_s) ** 2).sum() / n
        sparsity = y_rollout.abs().sum() / n
        total = reconstruction + self.lambda_forcing * forcing + self.eta_sparse * sparsity
        return dict(zip(AEDMP_TERMS, (reconstruction, forcing, sparsity, total)))


@torch.no_grad()
def non_integrated_reconstruction(
    autoencoder: TiedDenoisingAutoencoder, dmp: LatentDMPLayer, x: torch.Tensor
) -> dict:
    """The non-integrated model: a DMP fitted (least squares) in the latent space of an
    autoencoder trained alone, its rollout decoded. x (B, T, d)."""
    was_training = autoencoder.training
    autoencoder.eval()
    y = autoencoder.encode(x)
    w = dmp.fit_weights(y)
    y_rollout = dmp.rollout(w, y[:, 0], y[:, -1], dmp.initial_velocity(y))
    z = autoencoder.decode(y_rollout)
    autoencoder.train(was_training)
    return {"reconstruction": z, "latent_rollout": y_rollout, "latent": y, "weights": w}
