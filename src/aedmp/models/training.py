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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from aedmp.atomic import atomic_path, require_regular_file
from aedmp.data.errors import InputFileError
from aedmp.models.aedmp import AEDMP
from aedmp.models.autoencoder import TiedDenoisingAutoencoder, reconstruction_loss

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
    if name == "adam":
        return torch.optim.Adam(params, lr=lr)
    if name == "sgd":
        return torch.optim.SGD(params, lr=lr, momentum=0.9)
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


def pretrain_autoencoder(
    model: TiedDenoisingAutoencoder,
    frames: torch.Tensor,
    *,
    epochs: int,
    lr: float,
    batch_size: int,
    optimizer: str = "adam",
    generator: torch.Generator,
    on_epoch: Callable[[int, dict], None] | None = None,
) -> History:
    """Denoising pre-training (eq. 2) on frames (n, d): minibatches of shuffled frames,
    learning rate annealed from ``lr`` to 0 on a cosine schedule over the epochs."""
    model.train()
    opt = make_optimizer(optimizer, model.parameters(), lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(epochs, 1))
    history = History()
    n = frames.shape[0]
    for epoch in _progress(range(epochs), "pretrain"):
        order = torch.randperm(n, generator=generator).to(frames.device)
        total = 0.0
        for start in range(0, n, batch_size):
            batch = frames[order[start : start + batch_size]]
            noisy = model.corrupt(batch, generator=None if batch.is_cuda else generator)
            loss = reconstruction_loss(batch, model.decode(model.encode(noisy)))
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * batch.shape[0]
        schedule.step()
        terms = {"reconstruction": total / n}
        history.append(epoch, terms)
        if on_epoch:
            on_epoch(epoch, terms)
    model.eval()
    return history


def finetune_aedmp(
    model: AEDMP,
    sequences: torch.Tensor,
    *,
    epochs: int,
    lr: float,
    optimizer: str = "adam",
    generator: torch.Generator,
    on_epoch: Callable[[int, dict], None] | None = None,
) -> History:
    """Joint training by eq. 9 (+ eq. 10 when η > 0) on whole sequences (N, T, d): every
    update uses the whole batch of demonstrations, as the paper ("a whole sequence batch").

    Eq. 9 compares x with z̃ — no corruption: the autoencoder runs as at test time (no
    masking noise, first layer scaled by 1 − p) so that the start, goal and initial
    velocity the DMP layer reads from the encoder are those it is evaluated with."""
    model.train()
    model.autoencoder.eval()
    opt = make_optimizer(optimizer, model.parameters(), lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(epochs, 1))
    index = torch.arange(sequences.shape[0], device=sequences.device)
    history = History()
    for epoch in _progress(range(epochs), "finetune"):
        terms = model.loss_terms(
            sequences, index, generator=None if sequences.is_cuda else generator
        )
        opt.zero_grad(set_to_none=True)
        terms["total"].backward()
        opt.step()
        schedule.step()
        history.append(epoch, terms)
        if on_epoch:
            on_epoch(epoch, {k: float(v) for k, v in terms.items()})
    model.eval()
    return history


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
    builders = {"autoencoder": autoencoder_from_checkpoint, "aedmp": aedmp_from_checkpoint}
    kind = checkpoint.get("kind")
    if kind not in builders:
        raise refused(f"kind {kind!r} is neither 'aedmp' nor 'autoencoder'")
    try:
        builders[kind](checkpoint)
    except KeyError as exc:
        raise refused(f"no entry {exc.args[0]!r}") from None
    except (TypeError, ValueError, AttributeError, RuntimeError) as exc:
        detail = " ".join(str(exc).split())
        raise refused(f"its {kind} model cannot be rebuilt: {detail[:200]}") from None
    return checkpoint


# ---------------------------------------------------------------- whole training runs


def train_autoencoder_run(
    sequences, *, hidden, masking_p, epochs, lr, batch, optimizer, seed, device="auto"
) -> tuple[dict, History]:
    """Pre-train a denoising autoencoder on every frame of ``sequences`` (N, T, d) numpy.

    Returns (checkpoint dict, history). The checkpoint holds the ``state_dict`` and the
    constructor arguments, so :func:`autoencoder_from_checkpoint` rebuilds the model.
    """
    dev = resolve_device(device)
    gen = seed_everything(seed)
    frames = (
        torch.as_tensor(sequences, dtype=torch.float64).reshape(-1, sequences.shape[-1]).to(dev)
    )
    model = TiedDenoisingAutoencoder(frames.shape[-1], hidden, masking_p).double()
    # Initialise from the seeded generator, not the global one, so runs are reproducible.
    with torch.no_grad():
        for w in model.weights:
            bound = torch.nn.init.calculate_gain("tanh") * (6.0 / (w.shape[0] + w.shape[1])) ** 0.5
            w.copy_(torch.rand(w.shape, generator=gen, dtype=w.dtype) * 2 * bound - bound)
    model.to(dev)

    def report(epoch: int, terms: dict) -> None:
        log.info(
            "pretrain epoch %d/%d reconstruction %.6g", epoch + 1, epochs, terms["reconstruction"]
        )

    history = pretrain_autoencoder(
        model,
        frames,
        epochs=epochs,
        lr=lr,
        batch_size=batch,
        optimizer=optimizer,
        generator=gen,
        on_epoch=report,
    )
    checkpoint = {
        "kind": "autoencoder",
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "init": {
            "n_inputs": int(frames.shape[-1]),
            "hidden": [int(h) for h in hidden],
            "masking_p": float(masking_p),
        },
        "seed": int(seed),
        "device": str(dev),
    }
    return checkpoint, history


def autoencoder_from_checkpoint(checkpoint: dict) -> TiedDenoisingAutoencoder:
    init = checkpoint["init"]
    model = TiedDenoisingAutoencoder(init["n_inputs"], init["hidden"], init["masking_p"]).double()
    model.load_state_dict(checkpoint["state_dict"])
    model.eval()
    return model


def train_aedmp_run(
    sequences,
    ae_checkpoint: dict,
    *,
    lambda_forcing,
    eta_sparse,
    n_kernels,
    alpha_z,
    forcing,
    ridge,
    epochs,
    lr,
    optimizer,
    seed,
    device="auto",
) -> tuple[dict, History]:
    """DMP pre-training (least squares in the pre-trained latent space), then joint
    training of encoder, decoder and per-demonstration weights by eq. 9 (+ eq. 10)."""
    from aedmp.models.dmp_layer import LatentDMPLayer

    dev = resolve_device(device)
    gen = seed_everything(seed)
    x = torch.as_tensor(sequences, dtype=torch.float64).to(dev)
    autoencoder = autoencoder_from_checkpoint(ae_checkpoint).to(dev)
    layer = LatentDMPLayer(x.shape[1], n_kernels, alpha_z, forcing, ridge).to(dev)
    model = AEDMP(autoencoder, x.shape[0], layer, lambda_forcing, eta_sparse).double().to(dev)
    model.init_forcing_weights(x)

    def report(epoch: int, terms: dict) -> None:
        log.info(
            "finetune epoch %d/%d total %.6g reconstruction %.6g forcing %.6g sparsity %.6g",
            epoch + 1,
            epochs,
            terms["total"],
            terms["reconstruction"],
            terms["forcing"],
            terms["sparsity"],
        )

    with torch.no_grad():
        history0 = {
            k: float(v)
            for k, v in model.eval().loss_terms(x, torch.arange(x.shape[0], device=dev)).items()
        }
    log.info("after DMP pre-training (eval mode): %s", history0)

    history = finetune_aedmp(
        model, x, epochs=epochs, lr=lr, optimizer=optimizer, generator=gen, on_epoch=report
    )
    checkpoint = {
        "kind": "aedmp",
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "autoencoder_init": ae_checkpoint["init"],
        "dmp_init": {
            "n_steps": int(x.shape[1]),
            "n_kernels": int(n_kernels),
            "alpha_z": float(alpha_z),
            "forcing": forcing,
            "ridge": float(ridge),
        },
        "n_demos": int(x.shape[0]),
        "lambda_forcing": float(lambda_forcing),
        "eta_sparse": float(eta_sparse),
        "seed": int(seed),
        "device": str(dev),
        "loss_after_dmp_pretraining": history0,
    }
    return checkpoint, history


def aedmp_from_checkpoint(checkpoint: dict) -> AEDMP:
    from aedmp.models.dmp_layer import LatentDMPLayer

    init = checkpoint["autoencoder_init"]
    autoencoder = TiedDenoisingAutoencoder(init["n_inputs"], init["hidden"], init["masking_p"])
    layer = LatentDMPLayer(**checkpoint["dmp_init"])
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
