"""One model file for every trained model: the workflow's and ``aedmp fit``'s.

A model file is ``torch.save`` of one dict of tensors and plain values, read back with
``weights_only=True`` (a pickle of arbitrary objects is refused unread)::

    format, format_version   "aedmp-model", 2
    kind                     "autoencoder" | "aedmp" | "vaedmp": the network of the file;
                             its entries (``state_dict`` and constructor arguments) sit
                             beside these, as the ``*_from_checkpoint`` builders read them
    dataset                  the training data: ``arrays`` (sequences, radians,
                             full_radians (N, F, C), offset, scale (D,), channel and trial
                             names) and ``meta`` (the dataset sidecar: segmentation, frame
                             rate, dropped channels, and ``skeleton`` with the ASF text)
    denoising_autoencoder    an AE-DMP's pre-trained denoising autoencoder (a model file
                             dict of kind "autoencoder"; III-D imputes with it), if known
    training                 ``seed``, ``settings`` (as the settings objects' dicts) and
                             ``final_losses`` of the stage that trained the network
    software                 versions of aedmp, torch, numpy and Python that wrote it

So every command takes a model from either source: the normalisation, channels and
skeleton travel with the network. A file of the intermediate studies (a bundle of many
models) carries the same ``format`` entries and its own ``kind``.
"""

from __future__ import annotations

import contextlib
import io
import pickle
import platform
import warnings
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from aedmp import __version__
from aedmp.atomic import require_regular_file, verify_checksum, write_bytes_atomic
from aedmp.data.errors import InputFileError
from aedmp.data.preprocess import DATASET_ARRAYS, Dataset

FORMAT = "aedmp-model"
FORMAT_VERSION = 2
#: First bytes of a zip archive, the container ``torch.save`` writes.
ZIP_MAGIC = b"PK\x03\x04"
#: Dataset arrays stored as tensors, and those stored as lists of names.
_NUMERIC_ARRAYS = [name for name, (kinds, _) in DATASET_ARRAYS.items() if kinds == "f"]
_NAME_ARRAYS = [name for name, (kinds, _) in DATASET_ARRAYS.items() if kinds != "f"]


class ModelFileError(InputFileError):
    """A file that is not a usable aedmp model file; one line that names it and why."""


def _builders() -> dict:
    from aedmp.models.training import aedmp_from_checkpoint, autoencoder_from_checkpoint
    from aedmp.models.vaedmp import vaedmp_from_checkpoint

    return {
        "autoencoder": autoencoder_from_checkpoint,
        "aedmp": aedmp_from_checkpoint,
        "vaedmp": vaedmp_from_checkpoint,
    }


def pack_dataset(dataset: Dataset) -> dict:
    """A :class:`~aedmp.data.preprocess.Dataset` as tensors and plain values."""
    arrays = {
        name: torch.as_tensor(np.asarray(getattr(dataset, name), dtype=np.float64))
        for name in _NUMERIC_ARRAYS
    }
    arrays.update({name: list(getattr(dataset, name)) for name in _NAME_ARRAYS})
    return {"name": dataset.name, "arrays": arrays, "meta": dict(dataset.meta)}


def dataset_of(model: Mapping) -> Dataset:
    """The training dataset a model file carries (KeyError if it has none)."""
    packed = model["dataset"]
    arrays = packed["arrays"]
    return Dataset(
        name=packed["name"],
        **{name: arrays[name].numpy() for name in _NUMERIC_ARRAYS},
        **{name: [str(value) for value in arrays[name]] for name in _NAME_ARRAYS},
        meta=dict(packed["meta"]),
    )


def model_file(
    network: Mapping,
    dataset: Dataset | None = None,
    *,
    training: Mapping | None = None,
    denoising_autoencoder: Mapping | None = None,
) -> dict:
    """The model-file dict of ``network`` (a ``*_from_checkpoint`` dict with its ``kind``)."""
    state = {"format": FORMAT, "format_version": FORMAT_VERSION, **network}
    if dataset is not None:
        state["dataset"] = pack_dataset(dataset)
    if training is not None:
        state["training"] = dict(training)
    if denoising_autoencoder is not None:
        ae = dict(denoising_autoencoder)
        ae.pop("dataset", None)  # the AE-DMP's own dataset is the one it was trained on
        state["denoising_autoencoder"] = ae
    state["software"] = {
        "aedmp": __version__,
        "torch": str(torch.__version__),
        "numpy": np.__version__,
        "python": platform.python_version(),
    }
    return state


def save_torch_atomic(path: str | Path, obj: Any) -> None:
    """``torch.save`` of ``obj`` to ``path``, atomically and byte-reproducibly.

    Saved to memory first: ``torch.save`` to a file names the archive's folder after the
    file, here the random temporary name, so two saves of the same object differed in
    bytes (docs/faults.md); in memory it is always ``archive/``. Writing the bytes in
    Python also makes a full disk an ``OSError`` (ENOSPC) naming ``path``.
    """
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    write_bytes_atomic(path, buffer.getvalue())


def save_model_file(path: str | Path, state: Mapping) -> None:
    """Write a model-file dict atomically (``torch.save`` to memory, temporary name, rename)."""
    state = {"format": FORMAT, "format_version": FORMAT_VERSION, **state}
    save_torch_atomic(path, state)


def load_model_file(path: str | Path, kinds: tuple[str, ...] | None = None) -> dict:
    """Read a model file and check it: format, version, a known ``kind`` (one of ``kinds``
    if given) whose network rebuilds, and a dataset that fits it.

    Raises
    ------
    ModelFileError
        One line, ``PATH: not an aedmp model file (why)``: not a PyTorch file, damaged or
        truncated, objects other than tensors and plain values, no ``format`` entry (a
        foreign file), another format version, an unknown kind, entries missing or
        inconsistent.
    OSError
        Missing or unreadable file; :class:`~aedmp.atomic.NotARegularFileError` for a
        FIFO, device or directory (never opened).
    """
    require_regular_file(path)
    verify_checksum(path)

    def refused(reason: str) -> ModelFileError:
        return ModelFileError(f"{path}: not an aedmp model file ({reason})")

    with open(path, "rb") as handle:
        data = handle.read()
    if not data.startswith(ZIP_MAGIC):
        raise refused("not a PyTorch file")
    try:  # torch.load does not check the archive's CRCs: damaged tensor bytes load silently
        damaged = zipfile.ZipFile(io.BytesIO(data)).testzip()
    except (zipfile.BadZipFile, EOFError, ValueError, OSError):
        damaged = "the archive's directory"
    if damaged is not None:
        raise refused(f"a damaged or truncated PyTorch file: {damaged} fails its check")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e.g. about the pickle protocol of a foreign file
            state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        if "Weights only load failed" in str(exc):
            raise refused("it holds objects other than tensors and plain values") from None
        raise refused("a damaged or truncated PyTorch file") from None
    except Exception:  # a damaged archive: RuntimeError, EOFError, KeyError, ...
        raise refused("a damaged or truncated PyTorch file") from None
    if not isinstance(state, dict):
        raise refused(f"it holds a {type(state).__name__}, not a dict")
    if state.get("format") != FORMAT:
        raise refused(f"no 'format': {FORMAT!r} entry")
    version = state.get("format_version")
    if version != FORMAT_VERSION:
        raise ModelFileError(
            f"{path}: aedmp model file format version {version!r}; this aedmp "
            f"({__version__}) reads version {FORMAT_VERSION}"
        )
    builders = _builders()
    wanted = tuple(builders) if kinds is None else kinds
    kind = state.get("kind")
    if kind not in wanted:
        raise refused(f"kind {kind!r}, expected {' or '.join(map(repr, wanted))}")
    with refusing(path, f"its {kind} model cannot be rebuilt"):
        network = builders[kind](state)
        if "denoising_autoencoder" in state:
            builders["autoencoder"](state["denoising_autoencoder"])
        if "dataset" in state:
            _check_dataset(dataset_of(state), network)
    return state


@contextlib.contextmanager
def refusing(path: str | Path, what: str) -> Iterator[None]:
    """A missing entry (KeyError) or contents that do not fit together (TypeError,
    ValueError, ...: ``what: detail``) inside the block as a one-line ModelFileError,
    ``PATH: not an aedmp model file (...)``."""
    try:
        yield
    except KeyError as exc:
        raise ModelFileError(
            f"{path}: not an aedmp model file (no entry {exc.args[0]!r})"
        ) from None
    except (TypeError, ValueError, AttributeError, RuntimeError) as exc:
        detail = " ".join(str(exc).split())
        raise ModelFileError(f"{path}: not an aedmp model file ({what}: {detail[:200]})") from None


def _check_dataset(dataset: Dataset, network) -> None:
    """ValueError unless the dataset's arrays agree with each other and with ``network``."""
    n, f, d = dataset.sequences.shape
    expected = {
        "radians": (n, f, d),
        "full_radians": (n, f, len(dataset.all_channels)),
        "offset": (d,),
        "scale": (d,),
    }
    for name, shape in expected.items():
        if getattr(dataset, name).shape != shape:
            raise ValueError(f"{name} of shape {getattr(dataset, name).shape}, expected {shape}")
    if len(dataset.channels) != d or len(dataset.sequence_trials) != n:
        raise ValueError(f"{len(dataset.channels)} channel names for {d} channels")
    unknown = [c for c in dataset.channels if c not in dataset.all_channels]
    if unknown:
        raise ValueError(f"modelled channels {unknown} not in the channel layout")
    # the network's own inputs, or those of the encoder/decoder inside a latent-DMP model
    inputs = getattr(network, "n_inputs", None)
    if inputs is None:
        inputs = next(m.n_inputs for m in network.children() if hasattr(m, "n_inputs"))
    if inputs != d:
        raise ValueError(f"a network of {inputs} inputs for {d} channels")
    weights = getattr(network, "forcing_weights", None)
    if weights is not None and weights.shape[0] != n:
        raise ValueError(f"forcing weights of {weights.shape[0]} demonstrations for {n} sequences")


def describe(state: Mapping) -> dict:
    """What a model file holds, as plain values (``aedmp info``): the network, its
    training stages (the denoising pre-training too, for an AE-DMP), the data."""
    network = {
        k: v
        for k, v in state.items()
        if isinstance(v, (int, float, str)) and k not in ("format", "format_version")
    }
    for key in ("init", "autoencoder_init", "vae_init", "dmp"):
        if key in state:
            network[key] = state[key]
    stages = {}
    if "training" in state.get("denoising_autoencoder", {}):
        stages["pretrain"] = state["denoising_autoencoder"]["training"]
    if "training" in state:
        stages[state["training"].get("stage", state["kind"])] = state["training"]
    info = {
        "format_version": state["format_version"],
        "kind": state["kind"],
        "software": state.get("software", {}),
        "network": network,
        "training": stages,
        "has_denoising_autoencoder": "denoising_autoencoder" in state,
    }
    if "dataset" in state:
        dataset = dataset_of(state)
        meta = dataset.meta
        info.update(
            dataset=dataset.name,
            skeleton={k: v for k, v in meta.get("skeleton", {}).items() if k != "asf_text"},
            segmentation=meta.get("segmentation", {}),
            channels=list(dataset.channels),
            dropped_channels={
                "root": list(meta.get("dropped_root_channels", [])),
                "low_variance": dict(meta.get("dropped_low_variance_channels", {})),
            },
            n_sequences=int(dataset.sequences.shape[0]),
            frames=int(dataset.sequences.shape[1]),
            training_trials=[
                {
                    "trial": t,
                    "frames": meta.get("frames_before", {}).get(t),
                    "windows": dataset.sequence_trials.count(t),
                }
                for t in dict.fromkeys(dataset.sequence_trials)
            ],
        )
    return info
