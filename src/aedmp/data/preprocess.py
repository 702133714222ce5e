"""Preprocessing of CMU trials into the paper's datasets (Section III-A).

Notation
--------
A trial is a motion of ``T`` frames at 120 Hz with ``C = 62`` channels (root translation in
ASF length units, every other channel an angle).  A *dataset* is ``N`` sequences of
``F = 70`` frames each (the paper's "segmented or scaled to 70 frames") over ``D = 50``
channels: the root's 6 channels are dropped, and so are the channels whose variance over
the dataset is below a threshold (the paper's 6 near-constant clavicle/finger channels).

Steps, in order:

1. angles to radians, and Euler wrap-arounds unwrapped (``np.unwrap``), so that no channel
   jumps by about 2π between frames (the kicking and punching trials have such jumps);
   optionally (``glitch_repair: interpolate``) the tracking glitches that remain (jumps
   faster than any joint moves, :mod:`aedmp.data.glitches`) bridged by interpolation;
2. segmentation: ``window`` cuts ``window_frames`` consecutive frames from ``start_frame``
   and resamples them to ``F`` frames, ``resample`` scales the whole trial to ``F`` frames
   (linear interpolation on a uniform grid; both keep the end points);
3. channel selection (root and low-variance channels dropped, by name);
4. normalisation of every channel to zero mean within [-1, 1]:
   ``x_norm = (x - offset) / scale`` with ``offset`` the channel mean over the dataset and
   ``scale = max |x - offset|``; the map is stored so that every error can be reported in
   radians (``x = x_norm * scale + offset``).
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aedmp.atomic import atomic_path, require_regular_file, verify_checksum, write_json_atomic
from aedmp.data.amc import CMU_FRAME_RATE, ROOT_TRANSLATION_CHANNELS, parse_amc
from aedmp.data.asf import parse_asf, parse_asf_text
from aedmp.data.errors import InputFileError, read_text
from aedmp.data.glitches import Glitch, GlitchSettings, find_glitches, repair_glitches
from aedmp.settings import PreprocessSettings

ROOT_PREFIX = "root."
CMU_FRAME_RATE_HZ = CMU_FRAME_RATE


@dataclass(frozen=True)
class SegmentationSettings:
    """How a trial becomes fixed-length sequences (see module docstring); the defaults are
    :class:`aedmp.settings.PreprocessSettings`' (the config's)."""

    frames: int = PreprocessSettings.frames
    segmentation: str = PreprocessSettings.segmentation
    window_frames: int = PreprocessSettings.window_frames
    start_frame: int = PreprocessSettings.start_frame
    segments_per_trial: int = PreprocessSettings.segments_per_trial

    def __post_init__(self) -> None:
        if self.segmentation not in ("window", "resample"):
            raise ValueError(
                f"segmentation must be 'window' or 'resample', got {self.segmentation!r}"
            )
        if self.frames < 2 or self.window_frames < 2 or self.segments_per_trial < 1:
            raise ValueError(f"invalid segmentation settings: {self}")


def is_angle_channel(name: str) -> bool:
    """Every channel is an angle except the root's translation (``root.tx/ty/tz``)."""
    return name not in ROOT_TRANSLATION_CHANNELS


def _angle_columns(channels: Sequence[str]) -> list[int]:
    return [i for i, c in enumerate(channels) if is_angle_channel(c)]


def unwrap_angles(frames_rad: np.ndarray, channels: Sequence[str]) -> np.ndarray:
    """Remove 2π jumps of Euler angles along time.

    frames_rad: (T, C) radians (translations untouched). Returns a new (T, C) array.
    """
    out = np.array(frames_rad, dtype=np.float64, copy=True)
    angle_cols = _angle_columns(channels)
    out[:, angle_cols] = np.unwrap(out[:, angle_cols], axis=0)
    return out


def detect_trial_glitches(
    frames_rad: np.ndarray,
    channels: Sequence[str],
    settings: GlitchSettings,
    trial: str = "?",
    frame_rate: float = CMU_FRAME_RATE_HZ,
) -> list[Glitch]:
    """The glitches of one trial's angle channels (root translation left out).

    frames_rad: (T, C) radians, unwrapped (so a 2π wrap is never a glitch).
    """
    angle_cols = _angle_columns(channels)
    return find_glitches(
        np.degrees(np.asarray(frames_rad, dtype=np.float64)[:, angle_cols]),
        [channels[i] for i in angle_cols],
        frame_rate,
        settings.threshold_deg_s,
        settings.max_frames(frame_rate),
        trial=trial,
    )


def load_trial_radians(
    asf_path: str | Path, amc_path: str | Path, expected_frames: int | None = None
) -> tuple[np.ndarray, tuple[str, ...]]:
    """Parse one trial; return its frames (T, 62) in radians, unwrapped, and channel names.

    ``expected_frames``: the trial's frame count from the manifest (where known); any other
    count raises :class:`~aedmp.data.errors.ParseError`.
    """
    skeleton = parse_asf(asf_path)
    motion = parse_amc(amc_path, skeleton, expected_frames=expected_frames)
    return unwrap_angles(motion.radians(), motion.channels), tuple(motion.channels)


def resample_sequence(seq: np.ndarray, n_frames: int) -> np.ndarray:
    """Linear resampling of (T, C) to (n_frames, C) on a uniform grid; end points are kept."""
    seq = np.asarray(seq, dtype=np.float64)
    if seq.shape[0] < 2:
        raise ValueError(f"cannot resample a sequence of {seq.shape[0]} frame(s)")
    src = np.linspace(0.0, 1.0, seq.shape[0])
    dst = np.linspace(0.0, 1.0, n_frames)
    # np.interp is 1-d; the column loop is over channels of one trial (cheap, C = 62).
    return np.stack([np.interp(dst, src, seq[:, c]) for c in range(seq.shape[1])], axis=1)


def segment_trial(
    frames: np.ndarray, settings: SegmentationSettings, trial: str = "?"
) -> list[np.ndarray]:
    """Cut/scale one trial (T, C) into ``settings.frames``-frame sequences.

    ``window`` mode takes up to ``segments_per_trial`` consecutive, non-overlapping windows
    of ``window_frames`` source frames starting at ``start_frame`` (at least one, or an
    error naming the trial if it is too short); ``resample`` mode returns the whole trial
    scaled to ``frames``.
    """
    if settings.segmentation == "resample":
        return [resample_sequence(frames, settings.frames)]
    segments = []
    for k in range(settings.segments_per_trial):
        start = settings.start_frame + k * settings.window_frames
        stop = start + settings.window_frames
        if stop > frames.shape[0]:
            break
        segments.append(resample_sequence(frames[start:stop], settings.frames))
    if not segments:
        raise ValueError(
            f"trial {trial}: {frames.shape[0]} frames, too short for a window of "
            f"{settings.window_frames} frames starting at frame {settings.start_frame}"
        )
    return segments


def select_channels(
    sequences: np.ndarray, channels: Sequence[str], variance_threshold: float
) -> tuple[list[str], dict[str, float]]:
    """Channels kept (in frame order) and those dropped for low variance, with their variance.

    sequences: (N, F, C) radians. The root's channels are always dropped (not listed).
    """
    variance = sequences.reshape(-1, sequences.shape[-1]).var(axis=0)
    candidates = {c: float(v) for c, v in zip(channels, variance) if not c.startswith(ROOT_PREFIX)}
    dropped = {name: v for name, v in candidates.items() if v < variance_threshold}
    return [name for name in candidates if name not in dropped], dropped


@dataclass
class Normaliser:
    """Per-channel affine map to zero mean within [-1, 1]: ``x_norm = (x - offset_) / scale_``."""

    offset_: np.ndarray | None = None
    scale_: np.ndarray | None = None

    def fit(self, x: np.ndarray) -> Normaliser:
        """x: (..., D) radians."""
        flat = np.asarray(x, dtype=np.float64).reshape(-1, np.shape(x)[-1])
        self.offset_ = flat.mean(axis=0)
        spread = np.abs(flat - self.offset_).max(axis=0)
        # A channel that survived selection has non-zero spread; guard anyway so that a
        # constant channel maps to 0 rather than NaN.
        self.scale_ = np.where(spread > 0, spread, 1.0)
        return self

    def transform(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x) - self.offset_) / self.scale_

    def inverse_transform(self, x_norm: np.ndarray) -> np.ndarray:
        return np.asarray(x_norm) * self.scale_ + self.offset_


@dataclass
class Dataset:
    """A preprocessed dataset as stored in ``results/data/{name}.npz``.

    sequences:      (N, F, D) normalised to zero mean within [-1, 1]
    radians:        (N, F, D) the same in radians
    full_radians:   (N, F, 62) every channel (root included) in radians, for forward kinematics
    sequence_trials: (N,) trial id of each sequence
    channels:       (D,) kept channel names; all_channels: (62,) the trial's frame layout
    offset, scale:  (D,) the normalisation map
    """

    name: str
    sequences: np.ndarray
    radians: np.ndarray
    full_radians: np.ndarray
    sequence_trials: list[str]
    channels: list[str]
    all_channels: list[str]
    offset: np.ndarray
    scale: np.ndarray
    meta: dict = field(default_factory=dict)

    def to_radians(self, x_norm: np.ndarray) -> np.ndarray:
        """Map normalised (..., D) values back to radians."""
        return np.asarray(x_norm) * self.scale + self.offset

    def to_normalised(self, x_rad: np.ndarray) -> np.ndarray:
        return (np.asarray(x_rad) - self.offset) / self.scale

    def sequences_of(self, trial: str) -> np.ndarray:
        """Indices of the sequences cut from ``trial``."""
        idx = [i for i, t in enumerate(self.sequence_trials) if t == trial]
        if not idx:
            raise KeyError(
                f"dataset {self.name!r} has no sequence of trial {trial} (has {sorted(set(self.sequence_trials))})"
            )
        return np.asarray(idx)


def build_dataset(
    name: str,
    trials: Sequence[tuple[str, Path, Path]],
    settings: SegmentationSettings,
    variance_threshold: float,
    skipped: Sequence[dict] = (),
    expected_frames: Mapping[str, int] | None = None,
    glitches: GlitchSettings | None = None,
) -> Dataset:
    """Build a dataset from ``(trial_id, asf_path, amc_path)`` triples (all present on disk).

    ``glitches``: how tracking glitches are handled (default: found, not repaired).

    ``expected_frames``: trial id -> frame count the trial's AMC must have (the manifest's,
    as recorded in the download status); trials not in it are not checked. The first
    trial's ASF text is kept in the dataset (``meta["skeleton"]``), so that a model
    trained on it can write AMC files without its source tree.
    """
    expected_frames = expected_frames or {}
    if not trials:
        raise ValueError(
            f"dataset {name!r}: no trial available (skipped: {[s.get('trial') for s in skipped]})"
        )
    loaded = [
        (trial_id, *load_trial_radians(asf, amc, expected_frames.get(trial_id)), str(amc))
        for trial_id, asf, amc in trials
    ]
    asf_path = trials[0][1]
    asf_text = read_text(asf_path)
    skeleton = {
        "name": parse_asf_text(asf_text, source=str(asf_path)).name,
        "file": Path(asf_path).name,
        "asf_text": asf_text,
    }
    return dataset_from_trials(
        name,
        loaded,
        settings,
        variance_threshold,
        skipped=skipped,
        skeleton=skeleton,
        glitches=glitches,
    )


def dataset_from_trials(
    name: str,
    trials: Sequence[tuple[str, np.ndarray, Sequence[str], str]],
    settings: SegmentationSettings,
    variance_threshold: float,
    *,
    skipped: Sequence[dict] = (),
    frame_rate: float = CMU_FRAME_RATE_HZ,
    skeleton: Mapping[str, str] | None = None,
    glitches: GlitchSettings | None = None,
) -> Dataset:
    """III-A's dataset from parsed trials: ``(trial_id, frames, channels, source)`` with
    ``frames`` (T, C) radians, unwrapped, at ``frame_rate`` Hz; every trial the same
    ``channels`` layout. Segmentation, channel selection and normalisation as the module
    docstring says; ``skeleton`` (``name``, ``file``, ``asf_text``) is recorded in the
    metadata. ``glitches`` (default :class:`GlitchSettings`: none repaired): with
    ``repair="interpolate"`` every trial's glitches are bridged before segmentation and
    listed in ``meta["glitches_repaired"]``. Raises ValueError for no trial, a trial too
    short for one window, or layouts that differ (naming them).
    """
    if not trials:
        raise ValueError(f"dataset {name!r}: no trial given")
    glitches = glitches or GlitchSettings()
    segments, seq_trials, frames_before, repaired = [], [], {}, []
    layout = tuple(trials[0][2])
    for trial_id, frames, channels, source in trials:
        if tuple(channels) != layout:
            raise ValueError(
                f"dataset {name!r}: trial {trial_id} ({source}) has channel layout "
                f"{tuple(channels)}, expected {layout}"
            )
        frames_before[trial_id] = int(frames.shape[0])
        if glitches.repair != "none":
            found = detect_trial_glitches(frames, layout, glitches, trial_id, frame_rate)
            frames = repair_glitches(frames, layout, found, glitches.repair)
            repaired += [g.as_row() for g in found]
        for seg in segment_trial(frames, settings, trial_id):
            segments.append(seg)
            seq_trials.append(trial_id)
    full = np.stack(segments)  # (N, F, 62)
    kept, dropped = select_channels(full, layout, variance_threshold)
    cols = [layout.index(c) for c in kept]
    radians = full[:, :, cols]
    norm = Normaliser().fit(radians)
    meta = {
        "dataset": name,
        "trials_used": [t[0] for t in trials],
        "trials_skipped": list(skipped),
        "trial_sources": {t[0]: t[3] for t in trials},
        "frames_before": frames_before,
        "frames_after": settings.frames,
        "n_sequences": len(seq_trials),
        "sequence_trials": seq_trials,
        "segmentation": {
            "mode": settings.segmentation,
            "window_frames": settings.window_frames,
            "start_frame": settings.start_frame,
            "segments_per_trial": settings.segments_per_trial,
            "source_frame_rate_hz": float(frame_rate),
        },
        "channels": kept,
        "n_channels": len(kept),
        "dropped_root_channels": [c for c in layout if c.startswith(ROOT_PREFIX)],
        "dropped_low_variance_channels": dropped,
        "variance_threshold_rad2": variance_threshold,
        "normalisation": {
            "formula": "x_norm = (x_rad - offset) / scale",
            "offset": dict(zip(kept, norm.offset_.tolist())),
            "scale": dict(zip(kept, norm.scale_.tolist())),
        },
        "angle_unit": "rad",
        "unwrapped": True,
        "glitch_repair": {
            "method": glitches.repair,
            "threshold_deg_s": glitches.threshold_deg_s,
            "max_s": glitches.max_s,
        },
        "glitches_repaired": repaired,
    }
    if skeleton is not None:
        meta["skeleton"] = dict(skeleton)
    return Dataset(
        name=name,
        sequences=norm.transform(radians),
        radians=radians,
        full_radians=full,
        sequence_trials=seq_trials,
        channels=kept,
        all_channels=list(layout),
        offset=norm.offset_,
        scale=norm.scale_,
        meta=meta,
    )


def sequence_ids(dataset: Dataset) -> list[list]:
    """``[trial, segment]`` of every sequence: the trial it was cut from and which of that
    trial's segments it is (0 = the first window)."""
    seen: Counter[str] = Counter()
    ids = []
    for trial in dataset.sequence_trials:
        ids.append([trial, seen[trial]])
        seen[trial] += 1
    return ids


def take_sequences(
    dataset: Dataset, indices: Sequence[int], name: str, normaliser: Normaliser, meta: dict
) -> Dataset:
    """The sequences ``indices`` of ``dataset`` as a dataset normalised with ``normaliser``."""
    idx = np.asarray(indices, dtype=int)
    radians = dataset.radians[idx]
    return Dataset(
        name=name,
        sequences=normaliser.transform(radians),
        radians=radians,
        full_radians=dataset.full_radians[idx],
        sequence_trials=[dataset.sequence_trials[i] for i in idx],
        channels=list(dataset.channels),
        all_channels=list(dataset.all_channels),
        offset=normaliser.offset_,
        scale=normaliser.scale_,
        meta=meta,
    )


def select_trials(dataset: Dataset, trials: Sequence[str], name: str) -> Dataset:
    """The sequences of ``trials`` (in that order) as a dataset of their own.

    The normalisation map is refitted on the selected sequences: a model trained on them
    sees nothing of the others (paper III-A normalises the training data). The channel
    selection of ``dataset`` is kept, so every subset has the same channels. Raises
    KeyError naming a trial that ``dataset`` lacks.
    """
    missing = [t for t in trials if t not in dataset.sequence_trials]
    if missing:
        raise KeyError(f"dataset {dataset.name!r} has no sequences of trials {missing}")
    index = np.concatenate([dataset.sequences_of(t) for t in trials])
    subset = take_sequences(dataset, index, name, Normaliser().fit(dataset.radians[index]), {})
    subset.meta = {
        **{k: v for k, v in dataset.meta.items() if k not in ("trials_used", "name")},
        "name": name,
        "source_dataset": dataset.name,
        "trials_used": list(dict.fromkeys(subset.sequence_trials)),
        "train_sequences": sequence_ids(subset),
    }
    return subset


def save_dataset(dataset: Dataset, npz_path: str | Path, json_path: str | Path) -> None:
    """Write the arrays (npz) and the sidecar (JSON), each atomically."""
    with atomic_path(npz_path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **{name: np.asarray(getattr(dataset, name)) for name in DATASET_ARRAYS})
    write_json_atomic(json_path, dataset.meta)


class DatasetFileError(InputFileError):
    """A file that is not a dataset written by :func:`save_dataset`; names the file and why."""


#: The arrays of a dataset file: name -> (dtype kinds allowed, shape as named dimensions).
DATASET_ARRAYS = {
    "sequences": ("f", ("N", "F", "D")),
    "radians": ("f", ("N", "F", "D")),
    "full_radians": ("f", ("N", "F", "C")),
    "sequence_trials": ("U", ("N",)),
    "channels": ("U", ("D",)),
    "all_channels": ("U", ("C",)),
    "offset": ("f", ("D",)),
    "scale": ("f", ("D",)),
}


def load_dataset(npz_path: str | Path) -> Dataset:
    """Load a dataset written by :func:`save_dataset` (its sidecar is read if present).

    Raises
    ------
    DatasetFileError
        One line, ``PATH: not an aedmp dataset (why)``: not an ``.npz``, an array missing
        or of the wrong type or shape (see :data:`DATASET_ARRAYS`), a sidecar that is not
        a JSON object.
    OSError
        Missing or unreadable file; :class:`~aedmp.atomic.NotARegularFileError` for a
        FIFO, device or directory (never opened).
    """
    npz_path = Path(npz_path)
    require_regular_file(npz_path)
    verify_checksum(npz_path)

    def refused(reason: str) -> DatasetFileError:
        return DatasetFileError(f"{npz_path}: not an aedmp dataset ({reason})")

    try:
        with np.load(npz_path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except OSError:
        raise
    except Exception:  # np.load fails on a damaged file with ValueError, BadZipFile, ...
        raise refused("not a NumPy .npz archive of plain arrays") from None
    sizes: dict[str, int] = {}
    for name, (kinds, dims) in DATASET_ARRAYS.items():
        if name not in arrays:
            raise refused(f"no array {name!r}")
        array = arrays[name]
        if array.dtype.kind not in kinds or array.ndim != len(dims):
            raise refused(f"array {name!r} is {array.dtype} of shape {array.shape}")
        for dim, size in zip(dims, array.shape):
            if sizes.setdefault(dim, size) != size:
                raise refused(f"array {name!r} has {dim} = {size}, other arrays {sizes[dim]}")
    sidecar = npz_path.with_suffix(".json")
    meta = {}
    if sidecar.exists():
        require_regular_file(sidecar)
        verify_checksum(sidecar)
        try:
            meta = json.loads(sidecar.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise refused(f"sidecar {sidecar}: not JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise refused(f"sidecar {sidecar}: not a JSON object")
    # Name arrays become lists of Python str, as the Dataset fields are.
    fields = {
        k: arrays[k].tolist() if kinds == "U" else arrays[k]
        for k, (kinds, _) in DATASET_ARRAYS.items()
    }
    return Dataset(name=meta.get("dataset", npz_path.stem), meta=meta, **fields)
