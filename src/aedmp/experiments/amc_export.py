"""Write frame sequences as Acclaim AMC motion files (readable by :func:`aedmp.data.amc.parse_amc`
and by mocap viewers), and export a model's reconstruction or generation of a trial.

Layout written (see :mod:`aedmp.data.amc`)::

    # comment lines
    :FULLY-SPECIFIED
    :DEGREES
    1
    root tx ty tz rx ry rz
    lowerback rx ry rz
    ...

Bones appear in the order of the channel list given (normally the source trial's own AMC
order, ``Dataset.all_channels``), each with its dofs in the ASF's ``dof`` order; the list
must be the skeleton's channels exactly (checked with
:func:`aedmp.data.amc.channel_layout`). Values: angles in degrees, root translations in
ASF length units, rounded to 6 decimals (1e-6 deg, CMU's precision) and written by
:func:`aedmp.data.amc.write_amc`, the project's one AMC writer.

Frame rate: AMC has no frame-rate field and CMU data are played at 120 Hz. A dataset
sequence is a window of ``W`` source frames resampled to ``F = 70`` frames, i.e. sampled at
``(F − 1) / ((W − 1) / 120)`` Hz; :func:`resample_to_source_rate` maps it back to ``W``
frames at 120 Hz (linear interpolation, end points kept) so a viewer plays it at its real
speed.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from aedmp.data.amc import ROOT_TRANSLATION_CHANNELS, Motion, write_amc
from aedmp.data.asf import Skeleton
from aedmp.data.preprocess import Dataset, resample_sequence


def embed(
    full_rad: np.ndarray,
    all_channels: Sequence[str],
    values_rad: np.ndarray,
    channels: Sequence[str],
) -> np.ndarray:
    """Copy of ``full_rad`` (T, C) with the columns ``channels`` replaced by ``values_rad`` (T, D)."""
    out = np.array(full_rad, dtype=np.float64, copy=True)
    cols = [list(all_channels).index(c) for c in channels]
    out[..., cols] = values_rad
    return out


def resample_to_source_rate(frames: np.ndarray, window_frames: int) -> np.ndarray:
    """(F, C) frames of a resampled ``window_frames``-frame window -> (window_frames, C)."""
    return resample_sequence(frames, int(window_frames))


def write_frames_amc(
    path: str | os.PathLike,
    frames_rad: np.ndarray,
    channels: Sequence[str],
    skeleton: Skeleton,
    comments: Sequence[str] = (),
) -> None:
    """Write (T, C) frames (angles in radians) as an AMC file in degrees, values rounded
    to 6 decimals (CMU's precision), atomically (:func:`aedmp.data.amc.write_amc`)."""
    frames = np.array(frames_rad, dtype=np.float64, copy=True)
    if frames.ndim != 2 or frames.shape[1] != len(channels):
        raise ValueError(f"frames of shape {frames.shape} do not match {len(channels)} channels")
    angle = np.array([c not in ROOT_TRANSLATION_CHANNELS for c in channels])
    frames[:, angle] = np.rad2deg(frames[:, angle])
    motion = Motion(np.round(frames, 6) + 0.0, tuple(channels), "deg", source=str(path))
    write_amc(path, motion, skeleton, comments)


def window_frames_of(dataset: Dataset) -> int | None:
    """Source frames per sequence (the segmentation window) from the dataset's metadata."""
    seg = dataset.meta.get("segmentation") or {}
    return (
        int(seg["window_frames"])
        if seg.get("mode") == "window" and "window_frames" in seg
        else None
    )


# ----------------------------------------------------------------------------- models


def check_trained_on(checkpoint: dict, dataset: Dataset, model: str) -> None:
    """A model with weights per demonstration must have been trained on ``dataset``'s
    sequences, in that order (where its checkpoint records them)."""
    trained = checkpoint.get("sequence_trials")
    if trained is not None and list(trained) != list(dataset.sequence_trials):
        raise ValueError(
            f"{model} was trained on sequences {trained}, not on {dataset.name!r}'s "
            f"{dataset.sequence_trials}: its demonstration weights do not match"
        )


def model_trial_motion(
    checkpoint: dict,
    dataset: Dataset,
    trial: str,
    *,
    segment: int = 0,
    unit: int | None = None,
    level: float | None = None,
) -> tuple[np.ndarray, dict]:
    """A model's reconstruction of one sequence of ``trial``, optionally with latent unit
    ``unit`` held at ``level`` (tanh units) over every frame (III-C generation).

    ``checkpoint``: an AE-DMP (the decoded DMP rollout of the sequence's demonstration; the
    checkpoint must have been trained on ``dataset``'s sequences, in that order) or an
    autoencoder (the decoded encoding). Returns (T, 62) frames in radians -- the trial's
    own 62 channels with the model's D channels in place -- and a description.
    """
    import torch

    from aedmp.models.training import aedmp_from_checkpoint, autoencoder_from_checkpoint

    if (unit is None) != (level is None):
        raise ValueError("--unit and --level go together")
    idx = dataset.sequences_of(trial)
    if not 0 <= segment < idx.size:
        raise ValueError(
            f"trial {trial} has {idx.size} sequence(s) in {dataset.name!r}; segment {segment} does not exist"
        )
    i = int(idx[segment])
    x = torch.as_tensor(dataset.sequences[i : i + 1], dtype=torch.float64)
    kind = checkpoint.get("kind")
    init = checkpoint.get("autoencoder_init" if kind == "aedmp" else "init", {})
    if init.get("n_inputs", len(dataset.channels)) != len(dataset.channels):
        raise ValueError(
            f"the {kind} model has {init['n_inputs']} input channels, the dataset "
            f"{dataset.name!r} {len(dataset.channels)}: it was trained on another dataset"
        )
    with torch.no_grad():
        if kind == "aedmp":
            check_trained_on(checkpoint, dataset, "the AE-DMP")
            if checkpoint["n_demos"] != len(dataset.sequence_trials):
                raise ValueError(
                    f"the AE-DMP has {checkpoint['n_demos']} demonstrations, the dataset "
                    f"{len(dataset.sequence_trials)} sequences"
                )
            model = aedmp_from_checkpoint(checkpoint)
            latent = model.reconstruct(x, torch.as_tensor([i]))["latent_rollout"]
            decoder = model.autoencoder
        elif kind == "autoencoder":
            decoder = autoencoder_from_checkpoint(checkpoint)
            latent = decoder.encode(x)
        else:
            raise ValueError(f"checkpoint kind {kind!r} is neither 'aedmp' nor 'autoencoder'")
        if unit is not None:
            if not 0 <= unit < latent.shape[-1]:
                raise ValueError(f"unit {unit} outside the {latent.shape[-1]} latent units")
            latent = latent.clone()
            latent[..., unit] = float(level)
        z = decoder.decode(latent)[0].numpy()
    frames = embed(
        dataset.full_radians[i], dataset.all_channels, dataset.to_radians(z), dataset.channels
    )
    return frames, {"kind": kind, "trial": trial, "sequence_index": i, "unit": unit, "level": level}
