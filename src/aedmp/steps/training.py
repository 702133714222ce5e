"""Workflow steps of stage 5: autoencoder pre-training (eq. 2) and joint AE-DMP training (eq. 9)."""

from __future__ import annotations

import logging
from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.steps import params_of

log = logging.getLogger("aedmp")


def _write_history(path: str, history, extra: dict) -> None:
    write_json_atomic(path, {**extra, "epochs": history.epochs})


def pretrain_autoencoder(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import load_dataset
    from aedmp.models.autoencoder import AutoencoderSettings
    from aedmp.models.training import PretrainSettings, save_checkpoint, train_autoencoder_run

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    checkpoint, history = train_autoencoder_run(
        dataset.sequences,
        AutoencoderSettings.from_mapping(p["autoencoder"]),
        PretrainSettings.from_mapping(p["training"]),
        seed=p["seed"],
    )
    # History first, checkpoint last: the checkpoint is what downstream rules consume.
    _write_history(
        job.output.history, history, {"dataset": dataset.name, "seed": p["seed"], "settings": p}
    )
    save_checkpoint(job.output.model, checkpoint)


def train_aedmp(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import load_dataset
    from aedmp.dmp import DMPSettings
    from aedmp.models.training import (
        FinetuneSettings,
        load_checkpoint,
        save_checkpoint,
        train_aedmp_run,
    )

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    checkpoint, history = train_aedmp_run(
        dataset.sequences,
        load_checkpoint(job.input.autoencoder),
        DMPSettings.from_mapping(p["dmp"]),
        FinetuneSettings.from_mapping(p["training"]),
        lambda_forcing=p["lambda_forcing"],
        eta_sparse=p["eta_sparse"],
        seed=p["seed"],
    )
    checkpoint["sequence_trials"] = list(dataset.sequence_trials)
    _write_history(
        job.output.history, history, {"dataset": dataset.name, "seed": p["seed"], "settings": p}
    )
    save_checkpoint(job.output.model, checkpoint)
