"""Training loops: denoising-autoencoder pre-training (eq. 2) and joint AE-DMP
fine-tuning (eq. 9, eq. 10), deterministic on CPU for a given seed.

Determinism: every random draw (initialisation, shuffling, masking noise) comes from
generators seeded by ``seed``, and every operation of the CPU engine is deterministic
(``aedmp.models.engine``; on CUDA torch is asked for deterministic algorithms). On CPU two runs
on the same machine give identical parameters; across machines (other BLAS, other thread
counts) floating-point sums may associate differently and results differ in the last bits.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Mapping, Sequence

import torch

from aedmp.models import engine
from aedmp.models.aedmp import AEDMP
from aedmp.models.autoencoder import TiedDenoisingAutoencoder
from aedmp.models.dmp_layer import LatentDMPLayer
from aedmp.models.engine import AEDMP_TERMS, History, generator
from aedmp.settings import (
    AutoencoderSettings,
    DMPSettings,
    FinetuneSettings,
    PretrainSettings,
)

log = logging.getLogger(__name__)


def finetune_aedmps(
    models: Sequence[AEDMP],
    sequences: torch.Tensor,
    *,
    masking_generators: Sequence[torch.Generator] | None = None,
    dtype: torch.dtype = torch.float64,
    **run,
) -> list[History]:
    """Joint training by eq. 9 (+ eq. 10 when η > 0) of several AE-DMPs (same architecture;
    each its own λ and η) on the same whole sequences (N, T, d) -- or on one set of N
    sequences per model, (M, N, T, d) -- in one batched computation (:func:`engine.optimise`,
    which takes ``run``: ``epochs``, ``lr``, ``optimizer``, ``on_epoch``): every update uses
    the whole batch of demonstrations, as the paper ("a whole sequence batch").

    Without ``masking_generators`` the encoder runs as at test time; with them (one per
    model) its input carries the masking noise of eq. 2 (the two readings of
    ``training.finetune_masking``, docs/studies.md; :func:`engine.aedmp_updates`). Terms
    :data:`AEDMP_TERMS` (per-demonstration means); their gradients are those of
    :meth:`AEDMP.loss_terms` to rounding (tests/test_engine.py).
    """
    masking_p = models[0].autoencoder.masking_p
    build = functools.partial(
        engine.aedmp_updates,
        operators=models[0].dmp.linear_operators(dtype),
        forcing_form=models[0].dmp.forcing_form,
        first_scale=1.0 - masking_p,
        lambdas=torch.tensor([m.lambda_forcing for m in models], dtype=dtype),
        etas=torch.tensor([m.eta_sparse for m in models], dtype=dtype),
        masking_p=masking_p,
        generators=masking_generators,
    )
    return engine.optimise(
        models, sequences, build, AEDMP_TERMS, set_ndim=3, desc="finetune", dtype=dtype, **run
    )


# ---------------------------------------------------------------- whole training runs


def train_autoencoder_runs(
    sequences, settings: AutoencoderSettings, training: PretrainSettings, *, seeds: Sequence[int]
) -> list[tuple[dict, History]]:
    """Pre-train one denoising autoencoder per seed on every frame of ``sequences``
    (N, T, d) numpy, all seeds in one batched computation (:func:`engine.optimise`).

    Each seed's initialisation, shuffling and masking noise come from its own generator,
    so a seed gives the same model whichever seeds it is trained with. Returns one
    (checkpoint, history) per seed, in order; a checkpoint holds the ``state_dict`` and the
    constructor arguments, so :func:`autoencoder_from_checkpoint` rebuilds the model.
    """
    return train_autoencoder_folds([sequences], settings, training, seeds=seeds)[0]


def train_autoencoder_folds(
    fold_sequences,
    settings: AutoencoderSettings,
    training: PretrainSettings,
    *,
    seeds: Sequence[int],
) -> list[list[tuple[dict, History]]]:
    """:func:`train_autoencoder_runs` for several training sets of one shape (the folds of a
    leave-one-out study, each (N, T, d)): every (fold, seed) model in ONE batched
    computation, each on its own fold's frames, equal to the model of fold f trained alone
    (:func:`engine.fold_seed_batch`; up to the summation order of the batched products,
    tests/test_generalisation.py). Returns a list (per fold) of lists (per seed) of
    (checkpoint, history).
    """
    dev, xs, generators = engine.fold_seed_batch(fold_sequences, seeds, training.device)
    d = xs[0].shape[-1]
    frames = engine.batch_data(
        [x.reshape(-1, d) for x in xs], [f for f in range(len(xs)) for _ in seeds]
    )
    models = []
    for gen in generators:
        model = TiedDenoisingAutoencoder(d, settings.hidden, settings.masking_p).double()
        engine.glorot_tanh_(model.weights, gen)
        models.append(model.to(dev))
    epochs = training.epochs

    def report(i: int, epoch: int, terms: dict) -> None:
        fold, seed = i // len(seeds), seeds[i % len(seeds)]
        values = (fold, seed, epoch + 1, epochs, terms["reconstruction"])
        log.info("pretrain fold %d seed %d epoch %d/%d reconstruction %.6g", *values)

    # Denoising pre-training (eq. 2): minibatches of shuffled frames, each model its own
    # shuffling and masking noise from its generator (engine.denoising_updates).
    histories = engine.optimise(
        models,
        frames,
        functools.partial(
            engine.denoising_updates,
            masking_p=settings.masking_p,
            batch_size=training.batch,
            generators=generators,
        ),
        engine.AE_TERMS,
        set_ndim=2,
        epochs=epochs,
        lr=training.lr,
        optimizer=training.optimizer,
        desc="pretrain",
        on_epoch=report,
        dtype=engine.dtype_of(training.precision),
    )
    runs = []
    for index, (model, history) in enumerate(zip(models, histories)):
        checkpoint = {
            "kind": "autoencoder",
            "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
            "init": {
                "n_inputs": int(d),
                "hidden": list(settings.hidden),
                "masking_p": settings.masking_p,
            },
            "seed": int(seeds[index % len(seeds)]),
            "device": str(dev),
        }
        runs.append((checkpoint, history))
    return [runs[f * len(seeds) : (f + 1) * len(seeds)] for f in range(len(xs))]


def train_autoencoder_run(
    sequences, settings: AutoencoderSettings, training: PretrainSettings, *, seed: int
) -> tuple[dict, History]:
    """One seed of :func:`train_autoencoder_runs`."""
    return train_autoencoder_runs(sequences, settings, training, seeds=[seed])[0]


def autoencoder_from_checkpoint(checkpoint: dict) -> TiedDenoisingAutoencoder:
    init = checkpoint["init"]
    model = TiedDenoisingAutoencoder(init["n_inputs"], init["hidden"], init["masking_p"])
    return engine.restored(model, checkpoint)


def train_aedmp_runs(
    sequences,
    ae_checkpoints: Sequence[dict],
    dmp: DMPSettings,
    training: FinetuneSettings,
    *,
    lambda_forcing: float,
    eta_sparse: float,
    seeds: Sequence[int],
) -> list[tuple[dict, History]]:
    """For each seed: DMP pre-training (least squares in the latent space of that seed's
    pre-trained autoencoder, ``ae_checkpoints`` from :func:`train_autoencoder_runs`), then
    joint training of encoder, decoder and per-demonstration weights by eq. 9 with λ
    ``lambda_forcing`` (+ eq. 10 with η ``eta_sparse``; 0: plain AE-DMP) on the normalised
    demonstrations ``sequences`` (N, T, d) numpy; all seeds in one batched computation
    (:func:`train_aedmp_variants`). Returns one (checkpoint, history) per seed, in order.
    """
    penalties = {"aedmp": (lambda_forcing, eta_sparse)}
    return train_aedmp_variants(
        [sequences], [ae_checkpoints], dmp, training, penalties=penalties, seeds=seeds
    )["aedmp"][0]


def train_aedmp_folds(
    fold_sequences,
    fold_ae_checkpoints: Sequence[Sequence[dict]],
    dmp: DMPSettings,
    training: FinetuneSettings,
    *,
    lambda_forcing: float,
    eta_sparse: float,
    seeds: Sequence[int],
) -> list[list[tuple[dict, History]]]:
    """:func:`train_aedmp_runs` for several training sets of one shape (N, T, d) (the folds
    of a leave-one-out study), every (fold, seed) model in one batched computation, each on
    its own fold's sequences; ``fold_ae_checkpoints[f][s]`` is fold f's autoencoder of seed s.
    Returns a list (per fold) of lists (per seed) of (checkpoint, history).
    """
    penalties = {"aedmp": (lambda_forcing, eta_sparse)}
    return train_aedmp_variants(
        fold_sequences, fold_ae_checkpoints, dmp, training, penalties=penalties, seeds=seeds
    )["aedmp"]


def train_aedmp_variants(
    fold_sequences,
    fold_ae_checkpoints: Sequence[Sequence[dict]],
    dmp: DMPSettings,
    training: FinetuneSettings,
    *,
    penalties: Mapping[str, tuple[float, float]],
    seeds: Sequence[int],
) -> dict[str, list[list[tuple[dict, History]]]]:
    """AE-DMPs that differ only in the penalties of eq. 9/10 -- e.g. AE-DMP and its λ = 0
    ablation -- for every fold and seed, all in one batched computation.

    ``penalties`` maps a variant name to its (λ, η). Every variant starts from the same
    pre-trained autoencoders and DMP pre-training, and each model has its own λ and η in
    the batch, so every model equals the one trained alone with its penalties. Returns a
    dict: variant → list (per fold) of list (per seed) of (checkpoint, history).
    """
    if not penalties:
        raise ValueError("no variant to train")
    if len(fold_ae_checkpoints) != len(fold_sequences):
        raise ValueError(
            f"{len(fold_ae_checkpoints)} autoencoder sets for {len(fold_sequences)} folds"
        )
    for ae_checkpoints in fold_ae_checkpoints:
        if len(ae_checkpoints) != len(seeds):
            raise ValueError(f"{len(ae_checkpoints)} autoencoders for seeds {list(seeds)}")
    dev, xs, _ = engine.fold_seed_batch(fold_sequences, seeds, training.device)
    epochs = training.epochs
    n_demos, n_steps = xs[0].shape[:2]
    index = torch.arange(n_demos, device=dev)
    # Model order: variant, then fold, then seed.
    slots = [
        (variant, fold, seed, ae_checkpoint)
        for variant in penalties
        for fold, ae_checkpoints in enumerate(fold_ae_checkpoints)
        for seed, ae_checkpoint in zip(seeds, ae_checkpoints)
    ]
    names = [f"{variant} fold {fold} seed {seed}" for variant, fold, seed, _ in slots]
    models, before = [], []
    for (variant, fold, _, ae_checkpoint), name in zip(slots, names):
        x = xs[fold]
        autoencoder = autoencoder_from_checkpoint(ae_checkpoint).to(dev)
        layer = LatentDMPLayer(n_steps, dmp).to(dev)
        model = AEDMP(autoencoder, n_demos, layer, *penalties[variant]).double().to(dev)
        model.init_forcing_weights(x)
        with torch.no_grad():
            terms = {k: float(v) for k, v in model.eval().loss_terms(x, index).items()}
        log.info("%s after DMP pre-training (eval mode): %s", name, terms)
        models.append(model)
        before.append(terms)

    def report(i: int, epoch: int, terms: dict) -> None:
        values = " ".join(f"{k} {terms[k]:.6g}" for k in ("total", *AEDMP_TERMS[:-1]))
        log.info("finetune %s epoch %d/%d %s", names[i], epoch + 1, epochs, values)

    data = engine.batch_data(xs, [fold for _, fold, _, _ in slots])
    # The masking noise of eq. 2 (training.finetune_masking): each model's masks from its
    # own seed's generator, so a model equals the one trained alone whatever it is batched with.
    masking_generators = [generator(seed) for _, _, seed, _ in slots] if training.masking else None
    histories = finetune_aedmps(
        models,
        data,
        masking_generators=masking_generators,
        dtype=engine.dtype_of(training.precision),
        epochs=epochs,
        lr=training.lr,
        optimizer=training.optimizer,
        on_epoch=report,
    )
    runs = {variant: [[] for _ in xs] for variant in penalties}  # variant → fold → seed
    for (variant, fold, seed, ae_checkpoint), model, history, history0 in zip(
        slots, models, histories, before
    ):
        checkpoint = {
            "kind": "aedmp",
            "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
            "autoencoder_init": ae_checkpoint["init"],
            "n_steps": int(n_steps),
            "dmp": dmp.as_dict(),
            "n_demos": int(n_demos),
            "lambda_forcing": float(model.lambda_forcing),
            "eta_sparse": float(model.eta_sparse),
            "joint_masking": bool(training.masking),
            "seed": int(seed),
            "device": str(dev),
            "loss_after_dmp_pretraining": history0,
        }
        runs[variant][fold].append((checkpoint, history))
    return runs


def train_aedmp_run(
    sequences,
    ae_checkpoint: dict,
    dmp: DMPSettings,
    training: FinetuneSettings,
    *,
    lambda_forcing: float,
    eta_sparse: float,
    seed: int,
) -> tuple[dict, History]:
    """One seed of :func:`train_aedmp_runs`."""
    penalties = {"aedmp": (lambda_forcing, eta_sparse)}
    return train_aedmp_variants(
        [sequences], [[ae_checkpoint]], dmp, training, penalties=penalties, seeds=[seed]
    )["aedmp"][0][0]


def aedmp_from_checkpoint(checkpoint: dict) -> AEDMP:
    init = checkpoint["autoencoder_init"]
    autoencoder = TiedDenoisingAutoencoder(init["n_inputs"], init["hidden"], init["masking_p"])
    layer = LatentDMPLayer(checkpoint["n_steps"], DMPSettings.from_mapping(checkpoint["dmp"]))
    penalties = checkpoint["lambda_forcing"], checkpoint["eta_sparse"]
    return engine.restored(AEDMP(autoencoder, checkpoint["n_demos"], layer, *penalties), checkpoint)
