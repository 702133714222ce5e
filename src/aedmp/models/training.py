"""Training loops: denoising-autoencoder pre-training (eq. 2) and joint AE-DMP
fine-tuning (eq. 9, eq. 10), deterministic on CPU for a given seed.

Determinism: every random draw (initialisation, shuffling, masking noise) comes from
generators seeded by ``seed``; torch runs with deterministic algorithms. On CPU two runs
on the same machine give identical parameters; across machines (other BLAS, other thread
counts) floating-point sums may associate differently and results differ in the last bits.
"""

from __future__ import annotations

import logging
import pickle
import random
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from aedmp.atomic import atomic_path, require_regular_file
from aedmp.data.errors import InputFileError
from aedmp.models.aedmp import AEDMP
from aedmp.models.autoencoder import TiedDenoisingAutoencoder
from aedmp.settings import (
    AutoencoderSettings,
    DMPSettings,
    FinetuneSettings,
    PretrainSettings,
)

log = logging.getLogger(__name__)


def resolve_device(name: str = "auto") -> torch.device:
    """``auto`` → CUDA when available, else CPU; ``cpu``/``cuda`` as given."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("training.device is 'cuda' but no CUDA device is available")
    return torch.device(name)


def seed_everything(seed: int) -> torch.Generator:
    """Seed python, numpy and torch; return a torch generator for this run's draws."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True, warn_only=True)
    gen = torch.Generator()
    gen.manual_seed(seed)
    return gen


def make_optimizer(name: str, params, lr: float) -> torch.optim.Optimizer:
    # foreach: one update op for all parameters instead of one per tensor (the same
    # arithmetic; on CPU torch would otherwise loop over the tensors in Python).
    if name == "adam":
        return torch.optim.Adam(params, lr=lr, foreach=True)
    if name == "sgd":
        return torch.optim.SGD(params, lr=lr, momentum=0.9, foreach=True)
    raise ValueError(f"unknown optimizer {name!r} (expected 'adam' or 'sgd')")


def _progress(iterable, desc: str):
    try:
        from tqdm import tqdm

        return tqdm(iterable, desc=desc, mininterval=5.0, leave=False)
    except ImportError:  # tqdm is in environment.txt; keep training usable without it
        return iterable


@dataclass
class History:
    """Per-epoch losses (each a dict of loss terms)."""

    epochs: list[dict] = field(default_factory=list)

    def append(self, epoch: int, terms: dict) -> None:
        self.epochs.append(
            {
                "epoch": epoch,
                **{k: float(v.detach() if hasattr(v, "detach") else v) for k, v in terms.items()},
            }
        )


def _stack(models: Sequence[nn.Module]) -> dict:
    """The models' parameters stacked along a new leading axis (one slice per model), as
    leaf tensors to optimise: the batched losses below run every layer as one batched
    product over that axis. Buffers (the DMP layer's kernels and design matrix) follow from
    the shared settings, so every model has the same ones and ``models[0]``'s serve all."""
    params = {
        name: torch.stack([dict(m.named_parameters())[name].detach() for m in models])
        for name, _ in models[0].named_parameters()
    }
    for value in params.values():
        value.requires_grad_(True)
    return params


def _unstack_into(models: Sequence[nn.Module], params: dict) -> None:
    """Copy slice ``s`` of every stacked parameter back into ``models[s]``."""
    with torch.no_grad():
        for s, model in enumerate(models):
            for name, value in model.named_parameters():
                value.copy_(params[name][s])


#: Epochs between two progress lines in a training log (the first and last always appear).
LOG_EVERY = 100


def _reported(epoch: int, epochs: int) -> bool:
    return epoch == 0 or epoch == epochs - 1 or (epoch + 1) % LOG_EVERY == 0


def _stacked_autoencoder(params: dict, prefix: str = "") -> tuple[list, list, list]:
    """The stacked (M, …) weights, encoder biases and decoder biases of a tied autoencoder
    held under ``prefix`` in a :func:`_stack` parameter dict, layer by layer."""
    n_layers = sum(1 for name in params if name.startswith(f"{prefix}weights."))
    return tuple(
        [params[f"{prefix}{kind}.{i}"] for i in range(n_layers)]
        for kind in ("weights", "encoder_biases", "decoder_biases")
    )


def _encode_stacked(weights, biases, x: torch.Tensor, first_scale: float = 1.0) -> torch.Tensor:
    """:meth:`TiedDenoisingAutoencoder.encode` of M models at once: x (M or 1, n, d) →
    (M, n, k); ``first_scale`` multiplies W_1 where it meets the input (1 − p at test time)."""
    h = x
    for layer, (w, b) in enumerate(zip(weights, biases)):
        if layer == 0 and first_scale != 1.0:
            w = w * first_scale
        h = torch.tanh(h @ w.transpose(1, 2) + b[:, None, :])
    return h


def _decode_stacked(weights, biases, y: torch.Tensor) -> torch.Tensor:
    """:meth:`TiedDenoisingAutoencoder.decode` of M models at once: (M, n, k) → (M, n, d)."""
    g = y
    for w, b in zip(reversed(weights), reversed(biases)):
        g = torch.tanh(g @ w + b[:, None, :])
    return g


def _histories(rows: list[torch.Tensor], names: Sequence[str], n_models: int) -> list[History]:
    """Per-model histories from per-epoch (len(names), M) tensors of loss terms."""
    if not rows:
        return [History() for _ in range(n_models)]
    values = torch.stack(rows).tolist()  # (E, terms, M): one conversion, not one per value
    return [
        History(
            [
                {"epoch": epoch, **{name: row[j][s] for j, name in enumerate(names)}}
                for epoch, row in enumerate(values)
            ]
        )
        for s in range(n_models)
    ]


def _report(on_epoch, rows: list[torch.Tensor], names: Sequence[str], epoch: int) -> None:
    for s, values in enumerate(rows[-1].T.tolist()):
        on_epoch(s, epoch, dict(zip(names, values)))


def pretrain_autoencoders(
    models: Sequence[TiedDenoisingAutoencoder],
    frames: torch.Tensor,
    *,
    epochs: int,
    lr: float,
    batch_size: int,
    optimizer: str = "adam",
    generators: Sequence[torch.Generator],
    on_epoch: Callable[[int, int, dict], None] | None = None,
) -> list[History]:
    """Denoising pre-training (eq. 2) of several models of one architecture on the same
    frames (n, d), all in one batched computation.

    Each model ``s`` draws its own shuffling and masking noise from ``generators[s]``, in
    the order a model trained alone draws them, and the summed loss gives each model its
    own gradient; Adam and SGD act elementwise, so every model follows the trajectory it
    would follow alone. The models' parameters are stacked along a leading axis and the
    layers run as batched matrix products (one product per layer for all models, so the
    per-operation cost of a small network is paid once, not once per model).
    Minibatches of shuffled frames; the learning rate is cosine-annealed from ``lr`` to 0.

    Parameters
    ----------
    models : sequence of TiedDenoisingAutoencoder
        Initialised models with the same architecture and masking probability.
    frames : torch.Tensor, shape (n, d), or (M, n, d)
        The frames every model is trained on, or one set of ``n`` frames per model (the
        folds of a leave-one-out study: each model its own data of the same shape).
    generators : sequence of torch.Generator
        One per model.
    on_epoch : callable, optional
        ``on_epoch(model_index, epoch, terms)`` after the first, every ``LOG_EVERY``-th
        and the last epoch (the histories hold every epoch).

    Returns
    -------
    list of History
        One per model; the models hold their trained parameters, in eval mode.
    """
    for model in models:
        model.train()
    params = _stack(models)
    weights, enc_biases, dec_biases = _stacked_autoencoder(params)
    masking_p = models[0].masking_p
    opt = make_optimizer(optimizer, params.values(), lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(epochs, 1))
    per_model = frames.ndim == 3
    if per_model and frames.shape[0] != len(models):
        raise ValueError(f"{frames.shape[0]} frame sets for {len(models)} models")
    n = frames.shape[-2]
    model_index = torch.arange(len(models), device=frames.device)[:, None]
    rows: list[torch.Tensor] = []
    for epoch in _progress(range(epochs), "pretrain"):
        orders = [torch.randperm(n, generator=g).to(frames.device) for g in generators]
        totals = torch.zeros(len(models), dtype=frames.dtype, device=frames.device)
        for start in range(0, n, batch_size):
            picked = torch.stack([order[start : start + batch_size] for order in orders])
            batch = frames[model_index, picked] if per_model else frames[picked]  # (M, b, d)
            keep = torch.stack(
                [
                    torch.rand(batch.shape[1:], generator=g, dtype=batch.dtype) >= masking_p
                    for g in generators
                ]
            ).to(batch.device)
            z = _decode_stacked(
                weights, dec_biases, _encode_stacked(weights, enc_biases, batch * keep)
            )
            loss = ((batch - z) ** 2).sum(dim=-1).mean(dim=-1)  # eq. 1, one value per model
            opt.zero_grad(set_to_none=True)
            loss.sum().backward()
            opt.step()
            totals += loss.detach() * batch.shape[1]
        schedule.step()
        rows.append((totals / n)[None].cpu())
        if on_epoch and _reported(epoch, epochs):
            _report(on_epoch, rows, ("reconstruction",), epoch)
    _unstack_into(models, params)
    for model in models:
        model.eval()
    return _histories(rows, ("reconstruction",), len(models))


#: The loss terms of eq. 9/10, in the order the batched training records them.
AEDMP_TERMS = ("reconstruction", "forcing", "sparsity", "total")


def finetune_aedmps(
    models: Sequence[AEDMP],
    sequences: torch.Tensor,
    *,
    epochs: int,
    lr: float,
    optimizer: str = "adam",
    on_epoch: Callable[[int, int, dict], None] | None = None,
) -> list[History]:
    """Joint training by eq. 9 (+ eq. 10 when η > 0) of several AE-DMPs (same architecture;
    each its own λ and η) on the same whole sequences (N, T, d) -- or on one set of N
    sequences per model, (M, N, T, d) -- in one batched computation: every update
    uses the whole batch of demonstrations, as the paper ("a whole sequence batch").

    Eq. 9 compares x with z̃ — no corruption: the autoencoder runs as at test time (no
    masking noise, first layer scaled by 1 − p) so that the start, goal and initial
    velocity the DMP layer reads from the encoder are those it is evaluated with. So this
    stage draws nothing at random. Each model gets its own gradient and optimiser state
    (see :func:`pretrain_autoencoders`). The DMP layer enters through its linear maps
    (:meth:`LatentDMPLayer.linear_operators`), the same as :meth:`AEDMP.loss_terms` to
    rounding (tests/test_batched_training.py).

    Returns
    -------
    list of History
        One per model (terms :data:`AEDMP_TERMS`, per-demonstration means); the models
        hold their trained parameters, in eval mode.
    """
    from aedmp.dmp import forcing_amplitude

    for model in models:
        model.train()
        model.autoencoder.eval()
    params = _stack(models)
    weights, enc_biases, dec_biases = _stacked_autoencoder(params, "autoencoder.")
    forcing_weights = params["forcing_weights"]  # (M, N, k, K)
    layer = models[0].dmp
    operators = layer.linear_operators(sequences.dtype)
    scale = 1.0 - models[0].autoencoder.masking_p
    lambdas = torch.tensor([m.lambda_forcing for m in models], dtype=sequences.dtype)
    etas = torch.tensor([m.eta_sparse for m in models], dtype=sequences.dtype)
    per_model = sequences.ndim == 4
    if per_model and sequences.shape[0] != len(models):
        raise ValueError(f"{sequences.shape[0]} sequence sets for {len(models)} models")
    n_demos, n_steps, d = sequences.shape[-3:]
    x = sequences.reshape(-1, n_demos * n_steps, d)  # (M or 1, N·T, d)
    n_models = len(models)

    def loss_terms() -> torch.Tensor:
        y = _encode_stacked(weights, enc_biases, x, scale)
        y = y.reshape(n_models, n_demos, n_steps, -1)
        amplitude = forcing_amplitude(y[:, :, -1], y[:, :, 0], layer.forcing_form)
        w = forcing_weights if amplitude is None else forcing_weights * amplitude[..., None]
        w_t = w.transpose(-1, -2)  # (M, N, K, k)
        y_rollout = operators["from_y"] @ y + operators["from_w"] @ w_t
        f_target, f_fitted = operators["targets"] @ y, operators["design"] @ w_t
        z = _decode_stacked(weights, dec_biases, y_rollout.reshape(n_models, n_demos * n_steps, -1))
        reconstruction = ((x - z) ** 2).sum(dim=(1, 2)) / n_demos
        forcing = ((f_target - f_fitted) ** 2).sum(dim=(1, 2, 3)) / n_demos
        sparsity = y_rollout.abs().sum(dim=(1, 2, 3)) / n_demos
        total = reconstruction + lambdas * forcing + etas * sparsity
        return torch.stack([reconstruction, forcing, sparsity, total])  # (4, M)

    return optimise_stacked(
        models,
        params,
        loss_terms,
        AEDMP_TERMS,
        epochs=epochs,
        lr=lr,
        optimizer=optimizer,
        desc="finetune",
        on_epoch=on_epoch,
    )


def optimise_stacked(
    models: Sequence[nn.Module],
    params: dict,
    loss_terms: Callable[[], torch.Tensor],
    names: Sequence[str],
    *,
    epochs: int,
    lr: float,
    optimizer: str = "adam",
    desc: str = "train",
    on_epoch: Callable[[int, int, dict], None] | None = None,
) -> list[History]:
    """Full-batch training of M stacked models (:func:`_stack`): each epoch one update on
    ``loss_terms()``, a (len(names), M) tensor of loss terms whose last row is the total;
    the learning rate is cosine-annealed from ``lr`` to 0. Each model's total depends on
    its own slice of ``params`` only, so the summed total gives each its own gradient.

    Returns one :class:`History` per model; the models hold their trained parameters, in
    eval mode.
    """
    opt = make_optimizer(optimizer, params.values(), lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(epochs, 1))
    rows: list[torch.Tensor] = []
    for epoch in _progress(range(epochs), desc):
        terms = loss_terms()
        opt.zero_grad(set_to_none=True)
        terms[-1].sum().backward()
        opt.step()
        schedule.step()
        rows.append(terms.detach().cpu())
        if on_epoch and _reported(epoch, epochs):
            _report(on_epoch, rows, names, epoch)
    _unstack_into(models, params)
    for model in models:
        model.eval()
    return _histories(rows, names, len(models))


def save_checkpoint(path: str | Path, state: dict) -> None:
    """Save a dict of tensors/plain values atomically (``torch.save`` to a temp name, rename)."""
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


class CheckpointError(InputFileError):
    """A file that is not a usable aedmp checkpoint; the message names the file and why."""


def load_checkpoint(path: str | Path) -> dict:
    """Load a checkpoint written by :func:`save_checkpoint` and check that it is one.

    The file is read with ``weights_only=True``, so a pickle of arbitrary objects is refused
    unread. The dict must be of a known ``kind`` and rebuild its model.

    Raises
    ------
    CheckpointError
        One line, ``PATH: not an aedmp checkpoint (why)``.
    OSError
        Missing or unreadable file; :class:`~aedmp.atomic.NotARegularFileError` for a
        FIFO, device or directory (never opened).
    """
    require_regular_file(path)

    def refused(reason: str) -> CheckpointError:
        return CheckpointError(f"{path}: not an aedmp checkpoint ({reason})")

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e.g. about the pickle protocol of a foreign file
            checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except OSError:
        raise
    except pickle.UnpicklingError as exc:
        if "Weights only load failed" in str(exc):
            raise refused("it holds objects other than tensors and plain values") from None
        raise refused("not a PyTorch file") from None
    except Exception:  # torch.load fails on a damaged file with KeyError, EOFError, ...
        raise refused("not a PyTorch file") from None
    if not isinstance(checkpoint, dict):
        raise refused(f"it holds a {type(checkpoint).__name__}, not a dict")
    from aedmp.models.vaedmp import vaedmp_from_checkpoint  # it imports this module

    builders = {
        "autoencoder": autoencoder_from_checkpoint,
        "aedmp": aedmp_from_checkpoint,
        "vaedmp": vaedmp_from_checkpoint,
    }
    kind = checkpoint.get("kind")
    if kind not in builders:
        raise refused(f"kind {kind!r} is neither 'aedmp', 'autoencoder' nor 'vaedmp'")
    try:
        builders[kind](checkpoint)
    except KeyError as exc:
        raise refused(f"no entry {exc.args[0]!r}") from None
    except (TypeError, ValueError, AttributeError, RuntimeError) as exc:
        detail = " ".join(str(exc).split())
        raise refused(f"its {kind} model cannot be rebuilt: {detail[:200]}") from None
    return checkpoint


# ---------------------------------------------------------------- whole training runs


def _generator(seed: int) -> torch.Generator:
    gen = torch.Generator()
    gen.manual_seed(int(seed))
    return gen


def train_autoencoder_runs(
    sequences, settings: AutoencoderSettings, training: PretrainSettings, *, seeds: Sequence[int]
) -> list[tuple[dict, History]]:
    """Pre-train one denoising autoencoder per seed on every frame of ``sequences``
    (N, T, d) numpy, all seeds in one batched computation (:func:`pretrain_autoencoders`).

    Each seed's initialisation, shuffling and masking noise come from its own generator,
    so a seed gives the same model whichever seeds it is trained with.

    Returns
    -------
    list of (checkpoint, history)
        One per seed, in order. A checkpoint holds the ``state_dict`` and the constructor
        arguments, so :func:`autoencoder_from_checkpoint` rebuilds the model.
    """
    return train_autoencoder_folds([sequences], settings, training, seeds=seeds)[0]


def _equal_shapes(fold_sequences) -> None:
    shapes = {tuple(np.shape(x)) for x in fold_sequences}
    if len(shapes) != 1:
        raise ValueError(f"folds trained as one batch need data of one shape, got {sorted(shapes)}")


def train_autoencoder_folds(
    fold_sequences,
    settings: AutoencoderSettings,
    training: PretrainSettings,
    *,
    seeds: Sequence[int],
) -> list[list[tuple[dict, History]]]:
    """:func:`train_autoencoder_runs` for several training sets of one shape (the folds of a
    leave-one-out study, each (N, T, d)): every (fold, seed) model in ONE batched
    computation, each on its own fold's frames. Model (f, s) draws from seed ``s``'s
    generator as when fold ``f`` is trained alone, so it equals that model (up to the
    summation order of the batched products; tests/test_generalisation.py).

    Returns
    -------
    list (per fold) of list (per seed) of (checkpoint, history)
    """
    if not len(fold_sequences):
        raise ValueError("no training set")
    _equal_shapes(fold_sequences)
    dev = resolve_device(training.device)
    seed_everything(seeds[0])
    generators = [_generator(seed) for _ in fold_sequences for seed in seeds]
    d = np.shape(fold_sequences[0])[-1]
    per_fold = [
        torch.as_tensor(np.asarray(x), dtype=torch.float64).reshape(-1, d) for x in fold_sequences
    ]
    frames = (
        per_fold[0] if len(per_fold) == 1 else torch.stack([f for f in per_fold for _ in seeds])
    ).to(dev)
    models = []
    for gen in generators:
        model = TiedDenoisingAutoencoder(d, settings.hidden, settings.masking_p).double()
        # Initialise from the seeded generator, not the global one, so runs are reproducible.
        with torch.no_grad():
            for w in model.weights:
                gain = torch.nn.init.calculate_gain("tanh")
                bound = gain * (6.0 / (w.shape[0] + w.shape[1])) ** 0.5
                w.copy_(torch.rand(w.shape, generator=gen, dtype=w.dtype) * 2 * bound - bound)
        models.append(model.to(dev))
    epochs = training.epochs

    def report(index: int, epoch: int, terms: dict) -> None:
        log.info(
            "pretrain fold %d seed %d epoch %d/%d reconstruction %.6g",
            index // len(seeds),
            seeds[index % len(seeds)],
            epoch + 1,
            epochs,
            terms["reconstruction"],
        )

    histories = pretrain_autoencoders(
        models,
        frames,
        epochs=epochs,
        lr=training.lr,
        batch_size=training.batch,
        optimizer=training.optimizer,
        generators=generators,
        on_epoch=report,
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
    return [runs[f * len(seeds) : (f + 1) * len(seeds)] for f in range(len(fold_sequences))]


def train_autoencoder_run(
    sequences, settings: AutoencoderSettings, training: PretrainSettings, *, seed: int
) -> tuple[dict, History]:
    """One seed of :func:`train_autoencoder_runs`."""
    return train_autoencoder_runs(sequences, settings, training, seeds=[seed])[0]


def autoencoder_from_checkpoint(checkpoint: dict) -> TiedDenoisingAutoencoder:
    init = checkpoint["init"]
    model = TiedDenoisingAutoencoder(init["n_inputs"], init["hidden"], init["masking_p"]).double()
    model.load_state_dict(checkpoint["state_dict"])
    model.eval()
    return model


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
    pre-trained autoencoder), then joint training of encoder, decoder and
    per-demonstration weights by eq. 9 (+ eq. 10); all seeds in one batched computation
    (:func:`finetune_aedmps`).

    Parameters
    ----------
    sequences : numpy.ndarray, shape (N, T, d)
        Normalised demonstrations.
    ae_checkpoints : sequence of dict
        The pre-trained autoencoders (:func:`train_autoencoder_runs`), one per seed.
    dmp, training : DMPSettings, FinetuneSettings
    lambda_forcing, eta_sparse : float
        λ of eq. 9 and η of eq. 10 (0: plain AE-DMP).
    seeds : sequence of int

    Returns
    -------
    list of (checkpoint, history)
        One per seed, in order.
    """
    return train_aedmp_folds(
        [sequences],
        [ae_checkpoints],
        dmp,
        training,
        lambda_forcing=lambda_forcing,
        eta_sparse=eta_sparse,
        seeds=seeds,
    )[0]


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

    Returns
    -------
    list (per fold) of list (per seed) of (checkpoint, history)
    """
    return train_aedmp_variants(
        fold_sequences,
        fold_ae_checkpoints,
        dmp,
        training,
        penalties={"aedmp": (lambda_forcing, eta_sparse)},
        seeds=seeds,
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
    the batch, so every model equals the one trained alone with its penalties.

    Returns
    -------
    dict: variant → list (per fold) of list (per seed) of (checkpoint, history)
    """
    from aedmp.models.dmp_layer import LatentDMPLayer

    if not penalties:
        raise ValueError("no variant to train")
    if len(fold_ae_checkpoints) != len(fold_sequences):
        raise ValueError(
            f"{len(fold_ae_checkpoints)} autoencoder sets for {len(fold_sequences)} folds"
        )
    for ae_checkpoints in fold_ae_checkpoints:
        if len(ae_checkpoints) != len(seeds):
            raise ValueError(f"{len(ae_checkpoints)} autoencoders for seeds {list(seeds)}")
    _equal_shapes(fold_sequences)
    dev = resolve_device(training.device)
    seed_everything(seeds[0])
    epochs = training.epochs
    xs = [torch.as_tensor(np.asarray(x), dtype=torch.float64).to(dev) for x in fold_sequences]
    n_demos, n_steps = xs[0].shape[0], xs[0].shape[1]
    index = torch.arange(n_demos, device=dev)
    # Model order: variant, then fold, then seed.
    slots = [
        (variant, fold, seed, ae_checkpoint)
        for variant in penalties
        for fold, ae_checkpoints in enumerate(fold_ae_checkpoints)
        for seed, ae_checkpoint in zip(seeds, ae_checkpoints)
    ]
    models, before = [], []
    for variant, fold, seed, ae_checkpoint in slots:
        lambda_forcing, eta_sparse = penalties[variant]
        x = xs[fold]
        autoencoder = autoencoder_from_checkpoint(ae_checkpoint).to(dev)
        layer = LatentDMPLayer(n_steps, dmp).to(dev)
        model = AEDMP(autoencoder, n_demos, layer, lambda_forcing, eta_sparse).double().to(dev)
        model.init_forcing_weights(x)
        with torch.no_grad():
            terms = {k: float(v) for k, v in model.eval().loss_terms(x, index).items()}
        log.info(
            "%s fold %d seed %d after DMP pre-training (eval mode): %s", variant, fold, seed, terms
        )
        models.append(model)
        before.append(terms)

    def report(i: int, epoch: int, terms: dict) -> None:
        variant, fold, seed, _ = slots[i]
        log.info(
            "finetune %s fold %d seed %d epoch %d/%d total %.6g reconstruction %.6g "
            "forcing %.6g sparsity %.6g",
            variant,
            fold,
            seed,
            epoch + 1,
            epochs,
            terms["total"],
            terms["reconstruction"],
            terms["forcing"],
            terms["sparsity"],
        )

    single = len(xs) == 1
    data = xs[0] if single else torch.stack([xs[fold] for _, fold, _, _ in slots])
    histories = finetune_aedmps(
        models, data, epochs=epochs, lr=training.lr, optimizer=training.optimizer, on_epoch=report
    )
    runs: dict[str, list[list[tuple[dict, History]]]] = {
        variant: [[] for _ in xs] for variant in penalties
    }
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
    return train_aedmp_runs(
        sequences,
        [ae_checkpoint],
        dmp,
        training,
        lambda_forcing=lambda_forcing,
        eta_sparse=eta_sparse,
        seeds=[seed],
    )[0]


def aedmp_from_checkpoint(checkpoint: dict) -> AEDMP:
    from aedmp.models.dmp_layer import LatentDMPLayer

    init = checkpoint["autoencoder_init"]
    autoencoder = TiedDenoisingAutoencoder(init["n_inputs"], init["hidden"], init["masking_p"])
    layer = LatentDMPLayer(checkpoint["n_steps"], DMPSettings.from_mapping(checkpoint["dmp"]))
    model = AEDMP(
        autoencoder,
        checkpoint["n_demos"],
        layer,
        checkpoint["lambda_forcing"],
        checkpoint["eta_sparse"],
    ).double()
    model.load_state_dict(checkpoint["state_dict"])
    model.eval()
    return model
