"""Python API: fit AE-DMP to your own ASF/AMC recordings and use it on new ones.

::

    import aedmp

    model = aedmp.AEDMPModel().fit(["120_09.amc", "120_10.amc"], asf="120.asf")
    model.save("walk.aedmp")
    model = aedmp.load_model("walk.aedmp")
    motion = model.read_motion("120_13.amc")
    filled = model.impute(motion, missing=["rfemur", "rtibia"])     # III-D
    gap = model.impute(motion, gaps=[(119, 180)])                    # III-E
    steered = model.steer(motion, model.read_motion("other.amc"), 1.0)  # III-F
    model.write_motion(filled, "filled.amc")

What a model is
---------------
:meth:`AEDMPModel.fit` preprocesses the trials as the paper's workflow does (III-A: angles
to radians, Euler wrap-arounds unwrapped, windows of ``window_frames`` frames resampled to
``frames`` frames, the root's 6 channels and the near-constant channels dropped, every
channel normalised to zero mean within [-1, 1]), then trains with the project's settings
(:mod:`aedmp.settings`): the denoising autoencoder (eq. 2) and, from it, the AE-DMP
(eq. 9). Unlike the workflow (one window per trial), every non-overlapping window of a
trial is a demonstration unless ``windows_per_trial`` says otherwise. Both networks are
kept: the denoising autoencoder imputes missing joints (III-D), the AE-DMP does the rest.

How a recording is processed
----------------------------
A recording of ``T`` frames at ``r`` Hz is cut into windows of ``W = round(window_frames ·
r / r_model)`` frames (the training windows' duration), each resampled to the model's
``F`` frames and back. The windows tile the recording backwards from its last frame; the
first starts at frame 0 and supplies only the frames before the second. A recording shorter
than one window is refused. In a window the AE-DMP's version of the movement is: the encoder
applied frame by frame gives the latent trajectory ``y`` (F, k); a DMP is fitted to it by
least squares (eq. 8), rolled out from ``y[0]`` with ``y``'s initial velocity towards the
goal ``y[F-1]``, and decoded. Every output keeps the recording's own root motion and the
channels the model does not cover, and has one frame per input frame (the recording's
timing); modelled values keep the recording's own 2π branch where it has one.

Errors
------
:class:`ModelFileError` (a file that is not a model file of this format version) and
:class:`RecordingError` (a recording or request the model cannot serve) have one-line
messages naming the file and what was expected; both are
:class:`~aedmp.data.errors.InputFileError`, which the command line reports with exit 2.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Sequence
from contextlib import ExitStack, redirect_stderr
from pathlib import Path

import numpy as np
import torch

from aedmp.atomic import write_text_atomic
from aedmp.data.amc import Motion, amc_text, parse_amc
from aedmp.data.asf import parse_asf, parse_asf_text
from aedmp.data.errors import InputFileError, ParseError, read_text
from aedmp.data.preprocess import (
    CMU_FRAME_RATE_HZ,
    SegmentationSettings,
    dataset_from_trials,
    resample_sequence,
    unwrap_angles,
)
from aedmp.experiments.imputation import autoencoder_reconstructor, impute_iterative
from aedmp.experiments.missing_section import fill_aedmp
from aedmp.models.model_file import (
    ModelFileError,
    dataset_of,
    describe,
    load_model_file,
    model_file,
    refusing,
    save_model_file,
)
from aedmp.models.training import (
    aedmp_from_checkpoint,
    autoencoder_from_checkpoint,
    train_aedmp_run,
    train_autoencoder_run,
)
from aedmp.settings import (
    DEFAULT_GAP_FILL_METHOD,
    DEFAULT_IMPUTATION_STEPS,
    DEFAULT_LAMBDA_FORCING,
    DEFAULT_OBSERVED_FRAMES,
    AutoencoderSettings,
    DMPSettings,
    FinetuneSettings,
    PreprocessSettings,
    PretrainSettings,
)

#: Decimals of the values the model writes (1e-6 degrees in CMU files).
DECIMALS = 6


class RecordingError(InputFileError):
    """A recording (or a request on it) that the model cannot serve; one line, names it."""


#: A gap-filling method: ``fill(model, window, observed) -> filled``. ``window`` (F, D) is
#: one window of the recording on the model's grid, normalised (unobserved frames hold
#: nothing meaningful); ``observed`` (F,) bool marks the grid frames computed from observed
#: recording frames only; the leading ``DEFAULT_OBSERVED_FRAMES`` or more are observed, the
#: gap follows. Returns (F, D) normalised; only its gap frames are used.
GapFill = Callable[["AEDMPModel", np.ndarray, np.ndarray], np.ndarray]


def dmp_gap_fill(model: AEDMPModel, window: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """III-E's :data:`GapFill`: the decoded AE-DMP rollout (F, D) over the whole window,
    normalised, from the leading observed frames of the window.

    The start and initial velocity come from the observed frames, weights and goal from the
    nearest training demonstration, goal shifted by the start offset
    (:func:`aedmp.experiments.missing_section.fill_aedmp`, method ``nearest_shifted``);
    frames after the gap are not used.
    """
    n_obs = int(observed.size if observed.all() else np.argmin(observed))
    fill = fill_aedmp(model.aedmp_, model.train_sequences_, window[:n_obs], DEFAULT_GAP_FILL_METHOD)
    return fill["decoded"]


def window_tiling(n_frames: int, window: int) -> list[tuple[int, int, int]]:
    """Windows covering ``n_frames`` frames: ``(start, first, stop)`` per window, in order.

    Window ``i`` spans ``start .. start + window - 1`` and supplies frames ``first .. stop
    - 1``; the windows tile the frames backwards from the last, the first starts at 0 and
    supplies only the frames before the second. ``n_frames >= window`` is required.
    """
    if n_frames < window:
        raise ValueError(f"{n_frames} frames are fewer than one window of {window}")
    starts = [0, *range(n_frames % window or window, n_frames - window + 1, window)]
    return list(zip(starts, [0, *starts[1:]], [*starts[1:], n_frames]))


@dataclasses.dataclass(kw_only=True, eq=False)
class AEDMPModel:
    """AE-DMP on your own motion capture, scikit-learn style (module docstring).

    Parameters
    ----------
    frames : int
        ``F``, frames of the model's grid per window (paper: 70).
    window_frames : int
        Recording frames per window at the training frame rate (default 210 = 1.75 s at
        120 Hz, the workflow's).
    windows_per_trial : int, optional
        At most this many non-overlapping windows from the start of each training trial
        (the workflow: 1); default every window that fits.
    latent : int
        Latent units ``k`` (the last encoder layer; paper: 5).
    pretrain_epochs, finetune_epochs : int, optional
        Epochs of eq. 2 and eq. 9; defaults those of :class:`aedmp.settings.PretrainSettings`
        and :class:`aedmp.settings.FinetuneSettings` (3000, 2000).
    seed : int
        Seeds every random draw of the training.
    device : {"auto", "cpu", "cuda"}
        Where to train; the fitted model is used on CPU.
    variance_threshold : float
        Channels whose variance over the training windows is below this (rad²) are not
        modelled (the workflow's ``preprocess.variance_threshold``).

    Attributes (after :meth:`fit` or :func:`load_model`)
    -------------------------------------------------------
    channels_ : tuple of str
        The ``D`` modelled channels (``bone.dof``), in the training recordings' order.
    all_channels_ : tuple of str
        The training recordings' ``C`` channels.
    dropped_channels_ : dict
        ``{"root": [...], "low_variance": {channel: variance in rad²}}``.
    offset_, scale_ : numpy.ndarray, shape (D,)
        Normalisation ``x_norm = (x_rad - offset_) / scale_``.
    train_sequences_ : numpy.ndarray, shape (N, F, D)
        The normalised training windows (the AE-DMP's demonstrations, in order).
    autoencoder_ : TiedDenoisingAutoencoder
        The denoising autoencoder (eq. 2), eval mode.
    aedmp_ : AEDMP
        The AE-DMP (eq. 9), eval mode.
    skeleton_ : aedmp.data.asf.Skeleton
        The training skeleton (its ASF text is stored in the model file).
    frame_rate_ : float
        Frames per second of the training recordings.
    info_ : dict
        Everything else a model file records (settings, trials, losses, versions).
    """

    frames: int = PreprocessSettings.frames
    window_frames: int = PreprocessSettings.window_frames
    windows_per_trial: int | None = None
    latent: int = AutoencoderSettings().hidden[-1]
    pretrain_epochs: int = PretrainSettings().epochs
    finetune_epochs: int = FinetuneSettings().epochs
    seed: int = 0
    device: str = "auto"
    variance_threshold: float = PreprocessSettings.variance_threshold

    # ------------------------------------------------------------------------- fitting

    def fit(
        self,
        motions: Sequence[Motion | str | os.PathLike],
        asf: str | os.PathLike,
        *,
        frame_rate: float = CMU_FRAME_RATE_HZ,
        progress: bool = True,
    ) -> AEDMPModel:
        """Train the denoising autoencoder and the AE-DMP on ``motions``; returns ``self``.

        Parameters
        ----------
        motions : sequence of Motion or path
            Training trials: parsed motions (:func:`aedmp.data.amc.parse_amc` against
            ``asf``) or AMC files, parsed here at ``frame_rate``. All must share one
            channel layout and frame rate.
        asf : path
            The trials' ASF skeleton file; its text is kept in the model.
        frame_rate : float
            Frames per second of the AMC files given by path (CMU: 120).
        progress : bool
            Training progress bars on stderr; ``False`` silences stderr while training.

        Raises
        ------
        RecordingError
            No trial, a trial shorter than one window, layouts or frame rates that differ.
        ParseError, OSError
            An unreadable or invalid ASF/AMC file.
        """
        asf_text = read_text(asf)
        skeleton = parse_asf_text(asf_text, source=str(asf))
        motions = [
            m if isinstance(m, Motion) else parse_amc(m, skeleton, frame_rate) for m in motions
        ]
        if not motions:
            raise RecordingError("no training trial given")
        first = motions[0]
        for m in motions:
            if m.channels != first.channels:
                raise RecordingError(
                    f"{m.source}: channel layout differs from {first.source}'s: "
                    f"{_difference(first.channels, m.channels)}"
                )
            if m.frame_rate != first.frame_rate:
                raise RecordingError(
                    f"{m.source}: {m.frame_rate:g} Hz, but {first.source} is at "
                    f"{first.frame_rate:g} Hz: all training trials need one frame rate"
                )
            if m.n_frames < self.window_frames:
                raise RecordingError(
                    f"{m.source}: {m.n_frames} frames, shorter than one window: training "
                    f"trials need at least {self.window_frames} frames"
                )
        longest = max(m.n_frames for m in motions) // self.window_frames
        segmentation = SegmentationSettings(
            frames=self.frames,
            segmentation="window",
            window_frames=self.window_frames,
            segments_per_trial=self.windows_per_trial or longest,
        )
        dataset = dataset_from_trials(
            "fit",
            [
                (Path(m.source).stem, unwrap_angles(m.radians(), m.channels), m.channels, m.source)
                for m in motions
            ],
            segmentation,
            self.variance_threshold,
            frame_rate=first.frame_rate,
            skeleton={"name": skeleton.name, "file": Path(asf).name, "asf_text": asf_text},
        )
        sequences = dataset.sequences
        ae_settings = AutoencoderSettings(hidden=(*AutoencoderSettings().hidden[:-1], self.latent))
        pretrain = PretrainSettings(epochs=self.pretrain_epochs, device=self.device)
        finetune = FinetuneSettings(epochs=self.finetune_epochs, device=self.device)
        dmp = DMPSettings()
        with ExitStack() as stack:
            if not progress:
                stack.enter_context(redirect_stderr(stack.enter_context(open(os.devnull, "w"))))
            ae_checkpoint, ae_history = train_autoencoder_run(
                sequences, ae_settings, pretrain, seed=self.seed
            )
            aedmp_checkpoint, history = train_aedmp_run(
                sequences,
                ae_checkpoint,
                dmp,
                finetune,
                lambda_forcing=DEFAULT_LAMBDA_FORCING,
                eta_sparse=0.0,
                seed=self.seed,
            )
        pretrained = model_file(
            ae_checkpoint,
            training={
                "stage": "pretrain",
                "seed": int(self.seed),
                "settings": {"autoencoder": ae_settings.as_dict(), "pretrain": pretrain.as_dict()},
                "final_losses": ae_history.epochs[-1],
            },
        )
        state = model_file(
            aedmp_checkpoint,
            dataset,
            training={
                "stage": "finetune",
                "seed": int(self.seed),
                "settings": {
                    "dmp": dmp.as_dict(),
                    "finetune": finetune.as_dict(),
                    "lambda_forcing": DEFAULT_LAMBDA_FORCING,
                    "eta_sparse": 0.0,
                    "windows_per_trial": self.windows_per_trial,
                },
                "final_losses": history.epochs[-1],
            },
            denoising_autoencoder=pretrained,
        )
        self._set_state(state, skeleton_source=str(asf))
        return self

    def save(self, path: str | os.PathLike) -> None:
        """Write the model file (:mod:`aedmp.models.model_file`, the workflow's format),
        atomically; :func:`load_model` reads it back."""
        self._require_fitted()
        save_model_file(path, self._state)

    def _set_state(self, state: dict, skeleton_source: str) -> None:
        """Rebuild the networks and attributes from a model-file dict (built by :meth:`fit`
        or read by :func:`load_model`, which checks it)."""
        dataset = dataset_of(state)
        meta, pretrained = dataset.meta, state["denoising_autoencoder"]
        skeleton, segmentation = meta["skeleton"], meta["segmentation"]
        finetune = state.get("training", {}).get("settings", {})
        self._state = state
        self.info_ = describe(state)
        self.autoencoder_ = autoencoder_from_checkpoint(pretrained)
        self.aedmp_ = aedmp_from_checkpoint(state)
        self.channels_ = tuple(dataset.channels)
        self.all_channels_ = tuple(dataset.all_channels)
        self.dropped_channels_ = self.info_["dropped_channels"]
        self.offset_, self.scale_ = dataset.offset, dataset.scale
        self.train_sequences_ = dataset.sequences
        self.frame_rate_ = float(segmentation.get("source_frame_rate_hz", CMU_FRAME_RATE_HZ))
        self.skeleton_ = parse_asf_text(skeleton["asf_text"], source=skeleton_source)
        self.frames = int(dataset.sequences.shape[1])
        self.window_frames = int(segmentation["window_frames"])
        self.windows_per_trial = finetune.get(
            "windows_per_trial", segmentation.get("segments_per_trial")
        )
        self.latent = int(pretrained["init"]["hidden"][-1])
        pretrain = pretrained.get("training", {}).get("settings", {}).get("pretrain", {})
        self.pretrain_epochs = int(pretrain.get("epochs", self.pretrain_epochs))
        self.finetune_epochs = int(finetune.get("finetune", {}).get("epochs", self.finetune_epochs))
        self.seed = int(state.get("training", {}).get("seed", self.seed))
        self.device = pretrain.get("device", self.device)
        self.variance_threshold = float(
            meta.get("variance_threshold_rad2", self.variance_threshold)
        )

    def _require_fitted(self) -> None:
        if not hasattr(self, "_state"):
            raise RuntimeError("this AEDMPModel is not fitted: call fit() or load_model() first")

    # ------------------------------------------------------------------------- recordings

    def read_motion(
        self,
        path: str | os.PathLike,
        asf: str | os.PathLike | None = None,
        frame_rate: float | None = None,
    ) -> Motion:
        """Parse an AMC recording against ``asf`` (default: the model's skeleton) and check
        that it has every modelled channel.

        ``frame_rate``: the recording's frames per second (default: the model's).

        Raises
        ------
        RecordingError
            The recording does not parse against the model's own skeleton, or lacks
            modelled channels.
        ParseError, OSError
            An unreadable or invalid file (with ``asf`` given).
        """
        self._require_fitted()
        rate = self.frame_rate_ if frame_rate is None else float(frame_rate)
        if asf is not None:
            motion = parse_amc(path, parse_asf(asf), rate)
        else:
            try:
                motion = parse_amc(path, self.skeleton_, rate)
            except ParseError as exc:
                raise RecordingError(
                    f"{exc} (parsed against the model's skeleton "
                    f"{self.info_['skeleton']['file']}; give the recording's own with --asf)"
                ) from None
        self._columns(motion)
        return motion

    def write_motion(
        self,
        motion: Motion,
        path: str | os.PathLike,
        asf: str | os.PathLike | None = None,
        comments: Sequence[str] = (),
    ) -> None:
        """Write ``motion`` as an AMC file in its own angle unit, atomically.

        ``asf``: the skeleton it was parsed against (default: the model's). Every value is
        written as the shortest text that reads back as the same float64, so the frames
        and channels an operation leaves alone are the recording's exactly (CMU files have
        6 significant digits, e.g. ``-0.0942617`` and ``1.18525e-014``, which fixed-point
        text would round); the values the model computes are rounded to 1e-6 (degrees or
        radians) where they are made.
        """
        skeleton = self.skeleton_ if asf is None else parse_asf(asf)
        try:
            text = amc_text(motion, skeleton, comments)
        except ValueError as exc:
            raise RecordingError(str(exc)) from None
        write_text_atomic(path, text)

    def reconstruct(self, motion: Motion) -> Motion:
        """The AE-DMP's version of every window of ``motion`` (module docstring).

        Returns
        -------
        Motion
            Same channels, units, frame count and rate; the modelled channels replaced.
        """
        return self.steer(motion, None, 0.0)

    def steer(
        self, motion: Motion, goal_pose: Motion | np.ndarray | None, fraction: float = 1.0
    ) -> Motion:
        """The recording's movement steered towards another pose (III-F).

        The last window's DMP goal ``g = y[F-1]`` becomes ``g + fraction · (h(p) − g)``,
        with ``h(p)`` the encoded goal pose; every other window, and this one's start and
        weights, are as in :meth:`reconstruct` (``fraction = 0`` gives it exactly).

        Parameters
        ----------
        motion : Motion
        goal_pose : Motion or numpy.ndarray of shape (C,) or None
            A recording (its last frame is the pose) or one frame in ``motion``'s channel
            layout and units; ``None`` only with ``fraction == 0``.
        fraction : float
            0 = the reconstruction, 1 = steered to the pose's latent code; other values
            interpolate (or, outside [0, 1], extrapolate).
        """
        self._require_fitted()
        if not math.isfinite(fraction):
            raise RecordingError(f"fraction must be a finite number, got {fraction}")
        cols = self._columns(motion)
        window = self._window_of(motion)
        rad, unwrapped = _radians(motion)
        goal = None
        if goal_pose is not None:
            goal = self._encode_pose(goal_pose, motion)
        elif fraction != 0:
            raise RecordingError("a goal pose is needed for a non-zero fraction")
        x = self._normalise(unwrapped[:, cols])
        z = self._model_windows(x, window, goal, float(fraction))
        new = unwrapped.copy()
        new[:, cols] = self._denormalise(z)
        return _replaced(motion, new, cols, _wrap(rad, unwrapped))

    def impute(
        self,
        motion: Motion,
        missing: Sequence[str] = (),
        gaps: Sequence[tuple[int, int]] = (),
        *,
        steps: int = DEFAULT_IMPUTATION_STEPS,
        gap_fill: GapFill = dmp_gap_fill,
    ) -> Motion:
        """Fill missing joints (III-D) and/or gaps of frames (III-E) of ``motion``.

        Parameters
        ----------
        motion : Motion
        missing : sequence of str
            Bones (``rfemur``: all its modelled channels) or channels (``rfemur.rx``)
            missing in every frame: imputed frame by frame by the denoising chain (start at
            the training mean, ``steps`` passes through the denoising autoencoder, observed
            channels never changed). Their values in ``motion`` are ignored.
        gaps : sequence of (start, stop)
            Frame ranges ``start <= t < stop`` (0-based, Python-slice style) missing
            entirely. Each is filled by ``gap_fill`` in a window placed so that
            :data:`DEFAULT_OBSERVED_FRAMES` frames of the model's grid before the gap are
            observed; the root and other non-modelled channels are interpolated linearly
            across the gap (held after the last observed frame if the gap reaches the end).
            Their values in ``motion`` are ignored; frames outside the gaps are unchanged.
        steps : int
            Passes of the denoising chain (paper: k = 4).
        gap_fill : callable
            The method that fills a gap's window (:data:`GapFill`); default III-E's
            :func:`dmp_gap_fill`.
        """
        self._require_fitted()
        if not missing and not gaps:
            raise RecordingError("nothing to impute: give missing joints and/or frame gaps")
        cols = self._columns(motion)
        n = motion.n_frames
        gaps = self._check_gaps(motion, gaps)
        in_gap = np.zeros(n, bool)
        for start, stop in gaps:
            in_gap[start:stop] = True
        rad, unwrapped = _radians(motion, hold=in_gap)
        # Imputed joints are written on the unwrapped (training) branch, everything else
        # on the recording's own.
        wrap = _wrap(rad, unwrapped)
        x = self._normalise(unwrapped[:, cols])
        imputed = np.zeros(0, dtype=int)
        if missing:
            miss = self._missing_columns(missing)
            chain = autoencoder_reconstructor(self.autoencoder_)
            x = impute_iterative(chain, x, miss, steps, init=0.0)[-1]
            imputed = np.asarray(cols)[miss]
            wrap[:, imputed] = 0.0
        if gaps:
            window = self._window_of(motion)
            unfilled = in_gap.copy()
            for start, stop in gaps:
                x[start:stop] = self._fill_gap(x, unfilled, start, stop, window, gap_fill)
                unfilled[start:stop] = False
        new = unwrapped.copy()
        new[:, cols] = self._denormalise(x)
        out = _replaced(motion, new, imputed, wrap)
        return _with_gaps(out, unwrapped, new, gaps, cols, wrap)

    # ------------------------------------------------------------------------- internals

    def _columns(self, motion: Motion) -> list[int]:
        """Indices of the modelled channels in ``motion``; RecordingError naming the ones
        it lacks."""
        lacking = [c for c in self.channels_ if c not in motion.channels]
        if lacking:
            raise RecordingError(
                f"{motion.source}: the recording lacks {len(lacking)} of the model's "
                f"{len(self.channels_)} channels: {', '.join(lacking)} (the model was fitted "
                f"on skeleton {self.info_['skeleton']['file']})"
            )
        return [motion.channels.index(c) for c in self.channels_]

    def _window_of(self, motion: Motion) -> int:
        """Recording frames per window (the training window's duration at its rate)."""
        window = round(self.window_frames * motion.frame_rate / self.frame_rate_)
        if motion.n_frames < window:
            raise RecordingError(
                f"{motion.source}: {motion.n_frames} frames, shorter than one window: this "
                f"model needs at least {window} frames ({window / motion.frame_rate:.2f} s at "
                f"{motion.frame_rate:g} Hz)"
            )
        return window

    def _normalise(self, x_rad: np.ndarray) -> np.ndarray:
        return (x_rad - self.offset_) / self.scale_

    def _denormalise(self, x_norm: np.ndarray) -> np.ndarray:
        return x_norm * self.scale_ + self.offset_

    def _encode_pose(self, goal_pose: Motion | np.ndarray, motion: Motion) -> torch.Tensor:
        """Latent code (k,) of a goal pose: a recording's last frame or one frame (C,)."""
        if isinstance(goal_pose, Motion):
            cols = self._columns(goal_pose)
            pose = _radians(goal_pose)[1][-1, cols]
        else:
            frame = np.asarray(goal_pose, dtype=np.float64)
            if frame.shape != (len(motion.channels),):
                raise RecordingError(
                    f"goal pose of shape {frame.shape}; expected ({len(motion.channels)},), "
                    "one frame in the recording's channel layout"
                )
            pose_motion = Motion(frame[None], motion.channels, motion.angle_unit)
            pose = pose_motion.radians()[0, self._columns(motion)]
        with torch.no_grad():
            x = torch.as_tensor(self._normalise(pose)[None], dtype=torch.float64)
            return self.aedmp_.autoencoder.encode(x)[0]

    def _model_windows(
        self, x: np.ndarray, window: int, goal: torch.Tensor | None, fraction: float
    ) -> np.ndarray:
        """The AE-DMP version (T, D) of normalised frames x (T, D), window by window; the
        last window's goal moved by ``fraction`` towards ``goal`` (k,) if given."""
        tiling = window_tiling(x.shape[0], window)
        grid = np.stack([resample_sequence(x[s : s + window], self.frames) for s, _, _ in tiling])
        ae, layer = self.aedmp_.autoencoder, self.aedmp_.dmp
        with torch.no_grad():
            y = ae.encode(torch.as_tensor(grid, dtype=torch.float64))  # (n, F, k)
            targets = y[:, -1].clone()
            if goal is not None:
                targets[-1] = targets[-1] + fraction * (goal - targets[-1])
            rollout = layer.rollout(
                layer.fit_weights(y), y[:, 0], targets, layer.initial_velocity(y)
            )
            z = ae.decode(rollout).numpy()
        out = np.empty_like(x)
        for (start, first, stop), zi in zip(tiling, z):
            out[first:stop] = resample_sequence(zi, window)[first - start : stop - start]
        return out

    def _missing_columns(self, missing: Sequence[str]) -> np.ndarray:
        """Indices (into ``channels_``) of the named bones' or channels' modelled channels."""
        columns: list[int] = []
        for name in missing:
            name = name.strip().lower()
            hits = [
                i for i, c in enumerate(self.channels_) if c == name or c.split(".", 1)[0] == name
            ]
            if not hits:
                bones = ", ".join(dict.fromkeys(c.split(".", 1)[0] for c in self.channels_))
                raise RecordingError(
                    f"missing joint {name!r} is no modelled bone or channel (modelled bones: "
                    f"{bones})"
                )
            columns += [i for i in hits if i not in columns]
        return np.asarray(sorted(columns), dtype=int)

    def _check_gaps(self, motion: Motion, gaps) -> list[tuple[int, int]]:
        """The gaps as sorted (start, stop) pairs, each within the recording, disjoint."""
        checked = sorted((int(a), int(b)) for a, b in gaps)
        for a, b in checked:
            if not 0 <= a < b <= motion.n_frames:
                raise RecordingError(
                    f"{motion.source}: gap {a}:{b} is not a range of frames within its "
                    f"{motion.n_frames} frames (0 <= start < stop <= {motion.n_frames})"
                )
        for (a0, b0), (a1, _) in zip(checked, checked[1:]):
            if a1 < b0:
                raise RecordingError(f"gaps {a0}:{b0} and {a1}:... overlap")
        return checked

    def _fill_gap(
        self,
        x: np.ndarray,
        unfilled: np.ndarray,
        start: int,
        stop: int,
        window: int,
        gap_fill: GapFill,
    ) -> np.ndarray:
        """Normalised values (stop - start, D) for the gap ``start:stop`` of x (T, D).

        The window begins ``lead`` frames before the gap, the fewest that make
        :data:`DEFAULT_OBSERVED_FRAMES` grid frames observed, or earlier where the
        recording ends before the window would.
        """
        step = (window - 1) / (self.frames - 1)
        lead = math.ceil((DEFAULT_OBSERVED_FRAMES - 1) * step) + 1
        n = x.shape[0]
        begin = min(start - lead, n - window)
        if start - lead < 0:
            raise RecordingError(
                f"gap at frames {start + 1}-{stop} (AMC numbering): filling it needs {lead} "
                f"observed frames before it, it starts after {start}"
            )
        if stop > begin + window:
            raise RecordingError(
                f"gap at frames {start + 1}-{stop} (AMC numbering) is {stop - start} frames "
                f"long; this model fills at most {window - lead} frames ({window}-frame "
                f"window, {lead} observed)"
            )
        grid = resample_sequence(x[begin : begin + window], self.frames)
        src = np.arange(self.frames) * step
        bad = unfilled[begin : begin + window]
        observed = ~(bad[np.floor(src).astype(int)] | bad[np.ceil(src).astype(int)])
        filled = np.asarray(gap_fill(self, grid, observed), dtype=np.float64)
        if filled.shape != grid.shape:
            raise ValueError(f"gap fill returned shape {filled.shape}, expected {grid.shape}")
        return resample_sequence(filled, window)[start - begin : stop - begin]

    def describe(self) -> dict:
        """What the model file holds, as plain values (``aedmp info``)."""
        self._require_fitted()
        return dict(self.info_)


def load_model(path: str | os.PathLike) -> AEDMPModel:
    """Read an AE-DMP model file, written by :meth:`AEDMPModel.save` or by the workflow
    (``results/models/*/aedmp_seed*.pt``): one format (:mod:`aedmp.models.model_file`).

    Raises
    ------
    ModelFileError, OSError
        As :func:`aedmp.models.model_file.load_model_file` (one line, ``PATH: ...``), and
        for a model file that is not an AE-DMP or lacks what the API needs (the training
        data with its skeleton, the denoising autoencoder).
    """
    state = load_model_file(path, kinds=("aedmp",))
    for entry, what in (
        ("dataset", "its training data"),
        ("denoising_autoencoder", "the denoising autoencoder it was trained from"),
    ):
        if entry not in state:
            raise ModelFileError(f"{path}: an AE-DMP model file without {what} ({entry!r})")
    if "skeleton" not in state["dataset"]["meta"]:
        raise ModelFileError(f"{path}: an AE-DMP model file without its skeleton (ASF text)")
    model = AEDMPModel()
    with refusing(path, "its contents do not fit together"):
        model._set_state(state, skeleton_source=f"{path} (skeleton)")
    return model


# ----------------------------------------------------------------------------- helpers


def _difference(expected: Sequence[str], got: Sequence[str]) -> str:
    lacking = [c for c in expected if c not in got]
    extra = [c for c in got if c not in expected]
    if not lacking and not extra:
        return "same channels in another order"
    return f"lacks {lacking}, has extra {extra}"


def _radians(motion: Motion, hold: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The recording in radians (T, C), and unwrapped along time (np.unwrap); frames where
    ``hold`` (T,) is True take the previous frame's value first, so missing frames cannot
    put a 2π jump into the frames after them."""
    rad = motion.radians()
    if hold is None:
        return rad, unwrap_angles(rad, motion.channels)
    held_from = np.where(hold, 0, np.arange(len(rad)))  # a held frame: the last one before it
    return rad, unwrap_angles(rad[np.maximum.accumulate(held_from)], motion.channels)


def _wrap(rad: np.ndarray, unwrapped: np.ndarray) -> np.ndarray:
    """The multiple of 2π that takes unwrapped values back to the recording's branch."""
    return 2 * np.pi * np.round((rad - unwrapped) / (2 * np.pi))


def _file_units(values_rad: np.ndarray, motion: Motion) -> np.ndarray:
    """Radians (…, C) in ``motion``'s layout → its file units (angles in its angle unit),
    rounded to :data:`DECIMALS` decimals."""
    out = np.array(values_rad, dtype=np.float64, copy=True)
    if motion.angle_unit == "deg":
        mask = motion.angle_channel_mask
        out[..., mask] = np.rad2deg(out[..., mask])
    return np.round(out, DECIMALS)


def _with_gaps(
    motion: Motion,
    unwrapped: np.ndarray,
    new: np.ndarray,
    gaps: Sequence[tuple[int, int]],
    cols: Sequence[int],
    wrap: np.ndarray,
) -> Motion:
    """``motion`` with every gap's frames set: modelled channels ``cols`` from ``new``
    (T, C unwrapped radians), the others interpolated linearly in unwrapped radians
    between the frames around the gap (held after the last observed frame if the gap
    reaches the end); all moved by ``wrap`` (T, C) of the frame before the gap."""
    frames = np.array(motion.frames, copy=True)
    modelled = np.zeros(len(motion.channels), bool)
    modelled[list(cols)] = True
    for start, stop in gaps:
        before = unwrapped[start - 1]
        after = unwrapped[stop] if stop < motion.n_frames else before
        weight = (np.arange(start, stop) - (start - 1)) / (stop - (start - 1))
        values = before + weight[:, None] * (after - before)
        values[:, modelled] = new[start:stop, modelled]
        frames[start:stop] = _file_units(values + wrap[start - 1], motion)
    return dataclasses.replace(motion, frames=frames)


def _replaced(
    motion: Motion, new: np.ndarray, cols: Sequence[int], wrap: np.ndarray | float
) -> Motion:
    """``motion`` with the columns ``cols`` taken from ``new + wrap`` (T, C radians: the
    unwrapped values and the multiple of 2π that puts them on the wanted branch), in file
    units; every other value unchanged."""
    frames = np.array(motion.frames, copy=True)
    cols = np.asarray(cols, dtype=int)
    frames[:, cols] = _file_units(new + wrap, motion)[:, cols]
    return dataclasses.replace(motion, frames=frames)
