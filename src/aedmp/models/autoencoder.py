"""Tied-weight tanh denoising autoencoder (paper Section II-A, eq. 1 and 2).

Notation
--------
x ∈ [-1, 1]^d: one frame of normalised joint angles (d = 50).
Encoder layers l = 1..L: h_l = tanh(W_l h_{l-1} + b_l), h_0 = x, y = h_L (latent, 5-d).
Decoder layers mirror them with tied weights W'_l = W_lᵀ and their own biases b'_l:
g_{l-1} = tanh(W_lᵀ g_l + b'_l), g_L = y, z = g_0 (tanh output, since x ∈ [-1, 1]).
Loss: squared error L(x, z) = ‖x − z‖² (eq. 1), averaged over frames.

Masking noise (eq. 2): during training every input joint is set to 0 with probability p,
independently per frame and joint. At test time the paper keeps every joint and scales
the weights of the *first encoder layer* by (1 − p) (as in dropout), leaving the other
layers and all biases unchanged. Because W_1 is tied, the same matrix also appears (as
W_1ᵀ) in the decoder's output layer; the paper scales only the input layer, so the
scaling here is applied where W_1 multiplies the input and never in the decoder.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from aedmp.settings import AutoencoderSettings


class TiedTanhNetwork(nn.Module):
    """The encoder/decoder pair of every latent model here: weights W_l (s_{l+1}, s_l) of
    the layer sizes ``(n_inputs, *hidden)``, encoder biases b_l, and a tied decoder (W_lᵀ,
    its own biases b'_l, tanh). Subclasses give the encoder's last layer and the noise."""

    def __init__(self, n_inputs: int, hidden: Sequence[int]):
        super().__init__()
        self.n_inputs = int(n_inputs)
        self.hidden = tuple(int(h) for h in hidden)
        sizes = (self.n_inputs, *self.hidden)
        # W_l has shape (sizes[l+1], sizes[l]); the decoder uses W_lᵀ: one parameter per layer.
        self.weights = nn.ParameterList(
            [nn.Parameter(torch.empty(sizes[i + 1], sizes[i])) for i in range(len(sizes) - 1)]
        )
        self.encoder_biases = nn.ParameterList([nn.Parameter(torch.zeros(s)) for s in sizes[1:]])
        self.decoder_biases = nn.ParameterList([nn.Parameter(torch.zeros(s)) for s in sizes[:-1]])

    @property
    def latent_dim(self) -> int:
        return self.hidden[-1]

    def decode(self, y: torch.Tensor) -> torch.Tensor:
        """(…, latent_dim) → (…, d) through the tied decoder (W_lᵀ, own biases, tanh)."""
        g = y
        for w, b in zip(reversed(self.weights), reversed(self.decoder_biases)):
            g = torch.tanh(g @ w + b)
        return g


class TiedDenoisingAutoencoder(TiedTanhNetwork):
    """Denoising autoencoder ``n_inputs → hidden[0] → … → hidden[-1]`` with tied decoder:
    ``n_inputs`` the input (and output) dimension d, ``hidden`` the encoder layer sizes
    ((36, 20, 5) in the paper), ``masking_p`` the probability p of setting an input joint
    to 0 during training.

    The module follows torch's train/eval modes: ``train()`` applies masking noise,
    ``eval()`` applies the (1 − p) scaling of the first layer's weights.
    """

    def __init__(
        self,
        n_inputs: int = 50,
        hidden: Sequence[int] = AutoencoderSettings.hidden,
        masking_p: float = AutoencoderSettings.masking_p,
    ):
        if not 0.0 <= masking_p < 1.0:
            raise ValueError(f"masking_p must be in [0, 1), got {masking_p}")
        super().__init__(n_inputs, hidden)
        self.masking_p = float(masking_p)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        for w in self.weights:
            nn.init.xavier_uniform_(w, gain=nn.init.calculate_gain("tanh"))
        for b in (*self.encoder_biases, *self.decoder_biases):
            nn.init.zeros_(b)

    def corrupt(self, x: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Masking noise: each entry of ``x`` (…, d) set to 0 with probability p."""
        if self.masking_p == 0.0:
            return x
        uniform = torch.rand(x.shape, generator=generator, device=x.device, dtype=x.dtype)
        return x * (uniform >= self.masking_p)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """(…, d) → (…, latent_dim). In eval mode W_1 is scaled by (1 − p) (module docstring)."""
        h = x
        for layer, (w, b) in enumerate(zip(self.weights, self.encoder_biases)):
            if layer == 0 and not self.training:
                w = w * (1.0 - self.masking_p)
            h = torch.tanh(h @ w.T + b)
        return h

    def forward(
        self,
        x: torch.Tensor,
        generator: torch.Generator | None = None,
        keep: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Reconstruction z of x; masking noise is applied to the input in train mode.

        ``keep`` (same shape as x, boolean) is a masking pattern drawn beforehand (the
        batched training draws each model's noise itself); without it the noise is drawn
        here from ``generator``.
        """
        if self.training:
            x = x * keep if keep is not None else self.corrupt(x, generator)
        return self.decode(self.encode(x))


def reconstruction_loss(x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """Squared error ‖x − z‖² summed over joints, averaged over all other axes (eq. 1)."""
    return ((x - z) ** 2).sum(dim=-1).mean()
