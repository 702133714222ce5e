"""VAE-DMP: a probabilistic AE-DMP, the "subsequent work" the paper's conclusion announces
(Chen, Karl, van der Smagt, "Dynamic movement primitives in latent space of time-dependent
variational autoencoders", Humanoids 2016, embed DMPs in the latent space of a VAE; no
implementation of theirs is public, and what follows is our own construction on the
AE-DMP of this repository, not a re-implementation of theirs).

Notation
--------
x (B, T, d): B normalised demonstrations of T frames, d = 50 joints. Encoder (the
autoencoder's sizes 50-36-20, then a Gaussian latent of k = 5 units), frame by frame:
h_1 = tanh(W_1 x + b_1), h_2 = tanh(W_2 h_1 + b_2), μ = tanh(W_3 h_2 + b_3),
log σ² = W_v h_2 + b_v (linear), q(y_t | x_t) = N(μ_t, diag σ_t²). Decoder: the
autoencoder's, g_2 = tanh(W_3ᵀ y + b'_3), g_1 = tanh(W_2ᵀ g_2 + b'_2), z = tanh(W_1ᵀ g_1 + b'_1).

Tied weights (our choice). W_1, W_2 and the mean head W_3 are tied to the decoder as in
the autoencoder (W' = Wᵀ, own biases): the mean is the point the decoder is built to read,
so the mean path is exactly AE-DMP's tied autoencoder and the two models differ only by
what the VAE adds. The log-variance head W_v has no counterpart in the decoder (nothing
decodes a variance), so it is the one untied weight. Its bias starts at log σ² = −10
(σ ≈ 0.007): with a squared-error likelihood and β ≤ 1e-2 the optimal σ is of that order,
and Adam moves the bias by about the learning rate per step, so starting at σ = 1 would
spend the budgeted epochs decoding noise. The mean keeps the autoencoder's tanh, so the
latent has AE-DMP's scale (λ was set for it); a linear mean reconstructed no better
(walking, 1000 epochs: 1.35–1.40 against 1.30–1.50 per frame, seed noise; measured with
the batched training before 2026-12-17, whose first two encoder layers did not train).
No masking noise: the VAE's corruption is its latent noise (the autoencoder's masking
and its (1 − p) test-time scaling are not used).

DMP layer (AE-DMP's, ``aedmp.models.dmp_layer``), one weight set w_i per demonstration,
rolled out from the latent mean's start y0 = μ_0 with the mean's initial velocity towards
the mean's goal g = μ_{T−1}: ỹ = DMP(w_i, μ_0, μ̇_0, μ_{T−1}).

Decoded latent: ỹ_t + σ_t ⊙ ε_t, ε_t ~ N(0, I) — the DMP rollout of the mean carries the
posterior's per-frame noise (reparameterisation), so that σ is paid for by the
reconstruction and the KL term keeps it from collapsing. At evaluation ε = 0: the decoded
DMP rollout, as AE-DMP.

Loss per demonstration (summed over frames and units, averaged over demonstrations, as
``AEDMP.loss_terms``):

    Σ_t ‖x_t − dec(ỹ_t + σ_t ε_t)‖² + β Σ_t KL(q(y_t|x_t) ‖ N(0, I)) + λ Σ_t ‖f_t − f_s‖²

with KL = ½ Σ_units (μ² + σ² − 1 − log σ²) (closed form), f_t the forcing targets of the
mean trajectory μ (eq. 7; the targets of a sample would be dominated by the second
derivative of frame-wise noise) and f_s = f(s; w_i) (eq. 4).

Training: pre-training as a plain VAE on every frame (per-frame ELBO with the same β,
``‖x − dec(μ + σε)‖² + β KL``), DMP pre-training (least-squares weights of the encoded
means, eq. 8), then joint training of everything (encoder, decoder, variance head,
weights) by the loss above — as AE-DMP, and batched as AE-DMP (``aedmp.models.engine``:
seeds and the folds of a leave-one-out study as batch members, each model's initialisation
and reparameterisation noise from its own generator, so each equals the model trained
alone; tests/test_vaedmp.py).
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Sequence

import torch
from torch import nn

from aedmp.models import engine
from aedmp.models.autoencoder import TiedTanhNetwork
from aedmp.models.dmp_layer import LatentDMPLayer, LatentDMPModel
from aedmp.models.engine import VAE_TERMS, VAEDMP_TERMS, History, kl_to_standard_normal
from aedmp.settings import AutoencoderSettings, DMPSettings, PretrainSettings, VAEDMPSettings

log = logging.getLogger(__name__)

#: Initial bias of the log-variance head (σ ≈ 0.007 at the start of training).
LOGVAR_INIT = -10.0


def reparameterise(
    mu: torch.Tensor, logvar: torch.Tensor, eps: torch.Tensor | None
) -> torch.Tensor:
    """μ + σ ε (ε given, same shape as μ); ε = None → μ."""
    return mu if eps is None else mu + (0.5 * logvar).exp() * eps


class TiedGaussianVAE(TiedTanhNetwork):
    """Gaussian-latent VAE ``n_inputs → hidden[:-1] → (μ, log σ²) of hidden[-1]`` with the
    autoencoder's tied decoder (module docstring)."""

    def __init__(self, n_inputs: int = 50, hidden: Sequence[int] = AutoencoderSettings.hidden):
        super().__init__(n_inputs, hidden)
        if len(self.hidden) < 2:
            raise ValueError(f"hidden needs a layer before the latent, got {self.hidden}")
        self.logvar_weight = nn.Parameter(torch.empty(self.hidden[-1], self.hidden[-2]))
        self.logvar_bias = nn.Parameter(torch.full((self.hidden[-1],), LOGVAR_INIT))
        self.reset_parameters()

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """Glorot-uniform weights (tanh gain) drawn from ``generator``; biases 0, the
        log-variance bias :data:`LOGVAR_INIT`."""
        engine.glorot_tanh_([*self.weights, self.logvar_weight], generator)
        with torch.no_grad():
            for b in (*self.encoder_biases, *self.decoder_biases):
                b.zero_()
            self.logvar_bias.fill_(LOGVAR_INIT)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(…, d) → μ, log σ² (…, k)."""
        h = x
        for w, b in zip(self.weights[:-1], self.encoder_biases[:-1]):
            h = torch.tanh(h @ w.T + b)
        mu = torch.tanh(h @ self.weights[-1].T + self.encoder_biases[-1])
        logvar = h @ self.logvar_weight.T + self.logvar_bias
        return mu, logvar

    def forward(self, x: torch.Tensor, eps: torch.Tensor | None = None):
        """Returns (z, μ, log σ²); z decodes μ + σ ε (μ when ``eps`` is None)."""
        mu, logvar = self.encode(x)
        return self.decode(reparameterise(mu, logvar, eps)), mu, logvar


def vae_loss_terms(x: torch.Tensor, outputs: tuple, beta: float) -> dict:
    """Per-frame ELBO terms of the pre-training: ‖x − z‖² and KL, summed over joints and
    units, averaged over frames."""
    z, mu, logvar = outputs
    frames = x[..., 0].numel()
    reconstruction = ((x - z) ** 2).sum() / frames
    kl = kl_to_standard_normal(mu, logvar).sum() / frames
    return dict(zip(VAE_TERMS, (reconstruction, kl, reconstruction + beta * kl)))


class VAEDMP(LatentDMPModel):
    """The (pre-trained) ``vae`` with the DMP layer ``dmp`` in its latent space, one weight
    set for each of the ``n_demos`` training demonstrations (module docstring,
    :class:`LatentDMPModel`); ``beta``, ``lambda_forcing``: the weights of the KL term and
    of the forcing residual."""

    # AE-DMP's outputs with the posterior's log-variance after the latent (mean)
    outputs = (*LatentDMPModel.outputs[:3], "latent_logvar", *LatentDMPModel.outputs[3:])

    def __init__(
        self,
        vae: TiedGaussianVAE,
        n_demos: int,
        dmp: LatentDMPLayer,
        beta: float = VAEDMPSettings.beta,
        lambda_forcing: float = VAEDMPSettings.lambda_forcing,
    ):
        super().__init__("vae", vae, n_demos, dmp, lambda_forcing)
        self.beta = float(beta)

    def latent_mean(self, x: torch.Tensor) -> torch.Tensor:
        """The posterior mean μ (B, T, k)."""
        return self.vae.encode(x)[0]

    def forward(self, x: torch.Tensor, demo_index: torch.Tensor, eps: torch.Tensor | None = None):
        """Returns (z̃, ỹ, μ, log σ², f_t, f_s); z̃ decodes ỹ + σ ε (ỹ when eps is None)."""
        mu, logvar = self.vae.encode(x)
        y_rollout, f_target, f_fitted = self.dmp_outputs(mu, demo_index)
        z = self.vae.decode(reparameterise(y_rollout, logvar, eps))
        return z, y_rollout, mu, logvar, f_target, f_fitted

    def loss_terms_of(self, x: torch.Tensor, outputs: tuple) -> dict:
        """Each term as a per-demonstration mean (sums over frames and units)."""
        z, _, mu, logvar, f_t, f_s = outputs
        n = x.shape[0]
        reconstruction = ((x - z) ** 2).sum() / n
        kl = kl_to_standard_normal(mu, logvar).sum() / n
        forcing = ((f_t - f_s) ** 2).sum() / n
        total = reconstruction + self.beta * kl + self.lambda_forcing * forcing
        return dict(zip(VAEDMP_TERMS, (reconstruction, kl, forcing, total)))


# ---------------------------------------------------------------- batched training


def pretrain_vaes(
    models: Sequence[TiedGaussianVAE],
    frames: torch.Tensor,
    *,
    beta: float,
    generators: Sequence[torch.Generator],
    **run,
) -> list[History]:
    """Plain-VAE pre-training of several models on the same frames (n, d) -- or on one set
    of n frames per model, (M, n, d) (the folds of a leave-one-out study) -- full batch, in
    one batched computation (:func:`engine.optimise`, which takes ``run``: ``epochs``,
    ``lr``, ``optimizer``, ``on_epoch``, ``dtype``); model ``s`` draws its noise from
    ``generators[s]``. Terms :data:`VAE_TERMS`, per frame, as :func:`vae_loss_terms`."""
    build = functools.partial(engine.vae_updates, beta=beta, generators=generators)
    return engine.optimise(models, frames, build, VAE_TERMS, set_ndim=2, desc="vae pretrain", **run)


def finetune_vaedmps(
    models: Sequence[VAEDMP],
    sequences: torch.Tensor,
    *,
    generators: Sequence[torch.Generator],
    dtype: torch.dtype = torch.float64,
    **run,
) -> list[History]:
    """Joint training of several VAE-DMPs on the same sequences (N, T, d) -- or on one set
    of N sequences per model, (M, N, T, d) -- every update on the whole batch of
    demonstrations, in one batched computation (``run`` as :func:`pretrain_vaes`);
    reparameterisation noise (N, T, k) per model and epoch from ``generators[s]``. The
    terms (:data:`VAEDMP_TERMS`) and their gradients are :meth:`VAEDMP.loss_terms_of`'s to
    rounding (tests/test_engine.py)."""
    build = functools.partial(
        engine.vaedmp_updates,
        operators=models[0].dmp.linear_operators(dtype),
        forcing_form=models[0].dmp.forcing_form,
        betas=torch.tensor([m.beta for m in models], dtype=dtype),
        lambdas=torch.tensor([m.lambda_forcing for m in models], dtype=dtype),
        generators=generators,
    )
    return engine.optimise(
        models,
        sequences,
        build,
        VAEDMP_TERMS,
        set_ndim=3,
        desc="vaedmp finetune",
        dtype=dtype,
        **run,
    )


def train_vaedmp_runs(
    sequences,
    autoencoder: AutoencoderSettings,
    dmp: DMPSettings,
    settings: VAEDMPSettings,
    *,
    seeds: Sequence[int],
    device: str = "auto",
    optimizer: str = "adam",
    precision: str = PretrainSettings.precision,
) -> list[tuple[dict, dict]]:
    """For each seed: plain-VAE pre-training on every frame of ``sequences`` (N, T, d)
    numpy, DMP pre-training (least squares on the encoded means), joint training; all seeds
    in one batched computation per stage. Returns one (checkpoint, histories) per seed;
    ``histories`` is ``{"pretrain": [...], "finetune": [...]}`` (per-epoch loss terms) plus
    the loss after DMP pre-training.
    """
    return train_vaedmp_folds(
        [sequences],
        autoencoder,
        dmp,
        settings,
        seeds=seeds,
        device=device,
        optimizer=optimizer,
        precision=precision,
    )[0]


def train_vaedmp_folds(
    fold_sequences,
    autoencoder: AutoencoderSettings,
    dmp: DMPSettings,
    settings: VAEDMPSettings,
    *,
    seeds: Sequence[int],
    device: str = "auto",
    optimizer: str = "adam",
    precision: str = PretrainSettings.precision,
) -> list[list[tuple[dict, dict]]]:
    """:func:`train_vaedmp_runs` for several training sets of one shape (N, T, d) (the
    folds of a leave-one-out study): every (fold, seed) model in ONE batched computation
    per stage, each on its own fold's data, equal to the model of fold f trained alone
    (:func:`engine.fold_seed_batch`; up to the summation order of the batched products,
    tests/test_vaedmp.py). Returns a list (per fold) of lists (per seed) of
    (checkpoint, histories).
    """
    dev, xs, generators = engine.fold_seed_batch(fold_sequences, seeds, device)
    n_seeds = len(seeds)
    folds = [f for f in range(len(xs)) for _ in seeds]
    n_demos, n_steps, d = xs[0].shape
    vaes = []
    for gen in generators:
        vae = TiedGaussianVAE(d, autoencoder.hidden).double()
        vae.reset_parameters(gen)
        vaes.append(vae.to(dev))
    many = len(xs) > 1

    def name(i: int) -> str:
        return f"fold {i // n_seeds} seed {seeds[i % n_seeds]}" if many else f"seed {seeds[i]}"

    def report(stage: str, i: int, epoch: int, terms: dict) -> None:
        log.info("%s %s epoch %d: %s", stage, name(i), epoch + 1, terms)

    run = {"optimizer": optimizer, "dtype": engine.dtype_of(precision)}
    pre = pretrain_vaes(
        vaes,
        engine.batch_data([x.reshape(-1, d) for x in xs], folds),
        beta=settings.beta,
        generators=generators,
        epochs=settings.pretrain_epochs,
        lr=settings.pretrain_lr,
        on_epoch=functools.partial(report, "vae pretrain"),
        **run,
    )
    index = torch.arange(n_demos, device=dev)
    models, before = [], []
    for i, vae in enumerate(vaes):
        x = xs[i // n_seeds]
        layer = LatentDMPLayer(n_steps, dmp).to(dev)
        model = VAEDMP(vae, n_demos, layer, settings.beta, settings.lambda_forcing)
        model = model.double().to(dev)
        model.init_forcing_weights(x)
        with torch.no_grad():
            terms = {k: float(v) for k, v in model.loss_terms(x, index).items()}
        log.info("%s after DMP pre-training (mean, no noise): %s", name(i), terms)
        models.append(model)
        before.append(terms)
    fine = finetune_vaedmps(
        models,
        engine.batch_data(xs, folds),
        generators=generators,
        epochs=settings.finetune_epochs,
        lr=settings.finetune_lr,
        on_epoch=functools.partial(report, "vaedmp finetune"),
        **run,
    )
    runs = []
    for i, (model, h_pre, h_fine, terms) in enumerate(zip(models, pre, fine, before)):
        checkpoint = {
            "kind": "vaedmp",
            "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
            "vae_init": {"n_inputs": int(d), "hidden": list(autoencoder.hidden)},
            "n_steps": int(n_steps),
            "dmp": dmp.as_dict(),
            "n_demos": int(n_demos),
            "beta": settings.beta,
            "lambda_forcing": settings.lambda_forcing,
            "seed": int(seeds[i % n_seeds]),
            "device": str(dev),
            "loss_after_dmp_pretraining": terms,
        }
        histories = {
            "pretrain": h_pre.epochs,
            "finetune": h_fine.epochs,
            "loss_after_dmp_pretraining": terms,
        }
        runs.append((checkpoint, histories))
    return [runs[f * n_seeds : (f + 1) * n_seeds] for f in range(len(xs))]


def vaedmp_from_checkpoint(checkpoint: dict) -> VAEDMP:
    init = checkpoint["vae_init"]
    vae = TiedGaussianVAE(init["n_inputs"], init["hidden"])
    layer = LatentDMPLayer(checkpoint["n_steps"], DMPSettings.from_mapping(checkpoint["dmp"]))
    model = VAEDMP(
        vae, checkpoint["n_demos"], layer, checkpoint["beta"], checkpoint["lambda_forcing"]
    )
    return engine.restored(model, checkpoint)
