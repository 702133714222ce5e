"""Workflow steps of stage 5: autoencoder pre-training (eq. 2), joint AE-DMP training (eq. 9)
and VAE-DMP training."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.data.preprocess import load_dataset
from aedmp.settings import (
    AutoencoderSettings,
    DMPSettings,
    FinetuneSettings,
    PretrainSettings,
    VAEDMPSettings,
)
from aedmp.steps import params_of


def last_epoch(history):
    """The last epoch's loss terms of a training history: a :class:`History`, or VAE-DMP's
    ``{"pretrain": [...], "finetune": [...], ...}`` (the last epoch of each stage)."""
    if isinstance(history, dict):
        return {
            stage: history[stage][-1] if history.get(stage) else None
            for stage in ("pretrain", "finetune")
        }
    return history.epochs[-1] if history.epochs else None


def write_runs(job: SimpleNamespace, runs, dataset, p: dict, stage: str, pretrained=None) -> None:
    """Each seed's history, then its model file (what downstream rules consume) last;
    ``runs`` in the order of the rule's outputs (variant by variant, seed by seed).

    ``stage``: ``pretrain`` (denoising autoencoders), ``finetune`` (AE-DMPs) or ``vaedmp``.
    A model file carries its training data (normalisation, channels, skeleton) and, for an
    AE-DMP, ``pretrained``: the seed's denoising autoencoder file (read from the inputs).
    """
    from aedmp.models.model_file import model_file, save_model_file

    models, histories = list(job.output.models), list(job.output.histories)
    if not len(models) == len(histories) == len(runs) or len(runs) % len(p["seeds"]):
        raise ValueError(f"{len(runs)} runs for outputs {models}")
    seeds = p["seeds"] * (len(runs) // len(p["seeds"]))
    for k, ((checkpoint, history), seed, model_path, history_path) in enumerate(
        zip(runs, seeds, models, histories)
    ):
        checkpoint["sequence_trials"] = list(dataset.sequence_trials)
        # VAE-DMP's history is per training stage, the others' a list of epochs
        epochs = history if isinstance(history, dict) else {"epochs": history.epochs}
        write_json_atomic(
            history_path, {"dataset": dataset.name, "seed": seed, "settings": p, **epochs}
        )
        if stage == "pretrain":
            settings = {"autoencoder": p["autoencoder"], "pretrain": p["training"]}
        elif stage == "finetune":
            settings = {k: checkpoint[k] for k in ("dmp", "lambda_forcing", "eta_sparse")}
            settings["finetune"] = p["training"]
        else:
            settings = {k: p[k] for k in ("autoencoder", "dmp", "vaedmp")}
        training = {
            "stage": stage,
            "seed": int(seed),
            "settings": settings,
            "final_losses": last_epoch(history),
        }
        autoencoder = None if pretrained is None else pretrained[k % len(p["seeds"])]
        model = model_file(
            checkpoint, dataset, training=training, denoising_autoencoder=autoencoder
        )
        save_model_file(model_path, model)


def train_runs(p: dict, family: str, sequences, pretrained=None, *, folds: bool = False):
    """Every seed's ``family`` model (``autoencoder``, ``aedmp`` or ``vaedmp``) in one batch,
    with the settings of a training rule's ``params``: on one training set ``sequences``
    (N, T, d) (``train_{family}_runs``) or, with ``folds``, on a list of them of one shape
    (``train_{family}_folds``). ``pretrained``: an AE-DMP's autoencoder checkpoints, one per
    seed (per fold and seed with ``folds``)."""
    from aedmp.models import training, vaedmp

    if family == "autoencoder":
        trainer = training.train_autoencoder_folds if folds else training.train_autoencoder_runs
        settings = [AutoencoderSettings.from_mapping(p["autoencoder"])]
        settings.append(PretrainSettings.from_mapping(p["training"]))
        options = {}
    elif family == "aedmp":
        trainer = training.train_aedmp_folds if folds else training.train_aedmp_runs
        settings = [pretrained, DMPSettings.from_mapping(p["dmp"])]
        settings.append(FinetuneSettings.from_mapping(p["training"]))
        options = {k: p[k] for k in ("lambda_forcing", "eta_sparse")}
    else:
        trainer = vaedmp.train_vaedmp_folds if folds else vaedmp.train_vaedmp_runs
        settings = [AutoencoderSettings.from_mapping(p["autoencoder"])]
        settings += [DMPSettings.from_mapping(p["dmp"]), VAEDMPSettings.from_mapping(p["vaedmp"])]
        options = {k: p[k] for k in ("device", "optimizer", "precision")}
    return trainer(sequences, *settings, seeds=p["seeds"], **options)


def pretrain_autoencoder(job: SimpleNamespace) -> None:
    """Every seed's denoising autoencoder (eq. 2) on the training set, in one batch."""
    p, dataset = params_of(job), load_dataset(job.input.data)
    write_runs(job, train_runs(p, "autoencoder", dataset.sequences), dataset, p, "pretrain")


def train_aedmp(job: SimpleNamespace) -> None:
    """Every seed's AE-DMP (eq. 9, eq. 10 for the sparse variant), in one batch."""
    from aedmp.models.model_file import load_model_file

    p, dataset = params_of(job), load_dataset(job.input.data)
    pretrained = [load_model_file(path) for path in job.input.autoencoders]
    runs = train_runs(p, "aedmp", dataset.sequences, pretrained)
    write_runs(job, runs, dataset, p, "finetune", pretrained)


def train_vaedmp(job: SimpleNamespace) -> None:
    """Every seed's VAE-DMP (VAE pre-training, DMP pre-training, joint training), one batch."""
    p, dataset = params_of(job), load_dataset(job.input.data)
    write_runs(job, train_runs(p, "vaedmp", dataset.sequences), dataset, p, "vaedmp")


def train_aedmp_with_ablation(job: SimpleNamespace) -> None:
    """AE-DMP and its lambda = 0 ablation, every seed, in one batch (each its own lambda)."""
    from aedmp.models.model_file import load_model_file
    from aedmp.models.training import train_aedmp_variants

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    pretrained = [load_model_file(path) for path in job.input.autoencoders]
    variants = train_aedmp_variants(
        [dataset.sequences],
        [pretrained],
        DMPSettings.from_mapping(p["dmp"]),
        FinetuneSettings.from_mapping(p["training"]),
        penalties={name: tuple(values) for name, values in p["penalties"].items()},
        seeds=p["seeds"],
    )
    runs, names = [], []
    for name in p["penalties"]:
        runs += variants[name][0]
        names += [f"{name}_seed{seed}.pt" for seed in p["seeds"]]
    if [Path(path).name for path in job.output.models] != names:
        raise ValueError(f"outputs {list(job.output.models)} are not the models {names}")
    write_runs(job, runs, dataset, p, "finetune", pretrained)
