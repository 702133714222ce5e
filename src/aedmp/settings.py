"""Settings objects: every model's hyper-parameters as one frozen value per concern.

Each class mirrors one part of ``config/config.yaml`` (``dmp``, ``autoencoder``, the
``training.pretrain_*`` and ``training.finetune_*`` keys). The workflow builds them once
from the validated config, passes them through ``params:`` as plain dicts
(:meth:`as_dict`), and the steps rebuild them; checkpoints store the same dicts. The
defaults are the configuration schema's (``workflow/schemas/config.schema.yaml``); a test
keeps the two equal. Standard library only: the workflow imports this at parse time.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any, Literal

FORCING_FORMS = ("paper", "standard")
ForcingForm = Literal["paper", "standard"]
DEFAULT_N_KERNELS = 20
DEFAULT_ALPHA_Z = 25.0


class _Settings:
    """Shared by the settings dataclasses: to and from the plain dicts of params, JSON
    metrics and checkpoints."""

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]):
        """Build from a mapping of field values; an unknown key is an error naming it."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown {cls.__name__} field(s) {unknown}; expected {sorted(known)}")
        return cls(**dict(values))

    def as_dict(self) -> dict[str, Any]:
        """Plain ``dict``; tuples become lists (what JSON and Snakemake params hold)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


@dataclass(frozen=True)
class DMPSettings(_Settings):
    """The DMP settings every model shares (config key ``dmp``), as one value.

    Parameters
    ----------
    n_kernels : int
        ``K`` kernels per channel (paper III-B: 20).
    alpha_z : float
        Gain of the transformation system; ``beta_z = alpha_z / 4`` (critical damping).
    forcing : {"paper", "standard"}
        Eq. 4 as written, or with the ``s (g - y0)`` factor.
    ridge : float
        Tikhonov coefficient of the least-squares weight fit (eq. 8).
    """

    n_kernels: int = DEFAULT_N_KERNELS
    alpha_z: float = DEFAULT_ALPHA_Z
    forcing: ForcingForm = "paper"
    ridge: float = 1e-6

    def __post_init__(self) -> None:
        if self.forcing not in FORCING_FORMS:
            raise ValueError(f"dmp.forcing must be one of {FORCING_FORMS}, got {self.forcing!r}")
        if int(self.n_kernels) < 2:
            raise ValueError(f"dmp.n_kernels must be at least 2, got {self.n_kernels}")
        object.__setattr__(self, "n_kernels", int(self.n_kernels))
        object.__setattr__(self, "alpha_z", float(self.alpha_z))
        object.__setattr__(self, "ridge", float(self.ridge))


@dataclass(frozen=True)
class AutoencoderSettings(_Settings):
    """The autoencoder's architecture and noise (config key ``autoencoder``), as one value.

    Parameters
    ----------
    hidden : tuple of int
        Encoder layer sizes (paper III-B: 36, 20, 5); the decoder mirrors them.
    masking_p : float
        Probability ``p`` that an input joint is set to 0 during training (eq. 2).
    """

    hidden: tuple[int, ...] = (36, 20, 5)
    masking_p: float = 0.2

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        object.__setattr__(self, "masking_p", float(self.masking_p))


class _FromTrainingConfig(_Settings):
    """Build a settings dataclass from the config's ``training`` mapping, whose keys carry
    the stage as a prefix (``pretrain_epochs`` → ``epochs``); shared keys have none."""

    PREFIX = ""
    SHARED = ("optimizer", "device", "precision")

    @classmethod
    def config_keys(cls) -> dict[str, str]:
        """Field name → key in the config's ``training`` mapping."""
        return {
            f.name: f.name if f.name in cls.SHARED else f"{cls.PREFIX}{f.name}" for f in fields(cls)
        }

    @classmethod
    def from_training_config(cls, training: Mapping[str, Any]):
        """The fields of this stage, read from ``training``; a missing key is an error."""
        keys = cls.config_keys()
        missing = sorted(key for key in keys.values() if key not in training)
        if missing:
            raise ValueError(f"training settings lack {missing} (needed by {cls.__name__})")
        return cls(**{name: training[key] for name, key in keys.items()})


@dataclass(frozen=True)
class PretrainSettings(_FromTrainingConfig):
    """Denoising-autoencoder pre-training (eq. 2); config keys ``training.pretrain_*``.

    Parameters
    ----------
    epochs : int
        Passes over every frame; the learning rate is cosine-annealed to 0 over them.
    lr : float
        Initial learning rate.
    batch : int
        Frames per minibatch (4096: every frame of a dataset at once).
    optimizer : {"adam", "sgd"}
    device : {"auto", "cpu", "cuda"}
    precision : {"float32", "float64"}
        Floating-point type of the training arithmetic (models are stored and evaluated
        in float64 either way).
    """

    PREFIX = "pretrain_"
    epochs: int = 3000
    lr: float = 1e-2
    batch: int = 4096
    optimizer: str = "adam"
    device: str = "auto"
    precision: str = "float32"


@dataclass(frozen=True)
class FinetuneSettings(_FromTrainingConfig):
    """Joint AE-DMP training (eq. 9); config keys ``training.finetune_*``.

    Parameters
    ----------
    epochs : int
        Full-batch updates (every demonstration in each), cosine-annealed learning rate.
    lr : float
        Initial learning rate.
    optimizer : {"adam", "sgd"}
    device : {"auto", "cpu", "cuda"}
    precision : {"float32", "float64"}
        As :class:`PretrainSettings`.
    masking : bool
        Whether eq. 9's encoder input carries the masking noise of eq. 2 (a fresh mask per
        frame and epoch, first layer unscaled) or the autoencoder runs as at test time (no
        noise, first layer scaled by 1 − p). Evaluation is as at test time either way.
    """

    PREFIX = "finetune_"
    epochs: int = 2000
    lr: float = 1e-3
    optimizer: str = "adam"
    device: str = "auto"
    precision: str = "float32"
    masking: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.masking, bool):
            raise ValueError(
                f"training.finetune_masking must be true or false, got {self.masking!r}"
            )


@dataclass(frozen=True)
class PreprocessSettings(_Settings):
    """How trials become a dataset (config key ``preprocess``; paper III-A).

    Parameters
    ----------
    frames : int
        ``F`` frames per sequence (paper: 70).
    segmentation : {"window", "resample"}
        Cut ``window_frames`` consecutive frames from ``start_frame`` (up to
        ``segments_per_trial`` consecutive windows) and resample them to ``F``, or scale
        the whole trial to ``F`` frames.
    window_frames, start_frame, segments_per_trial : int
        The window (source frames at 120 Hz: 210 = 1.75 s), where the first starts, and
        how many a trial gives at most.
    variance_threshold : float
        Channels whose variance over the dataset is below this (rad²) are not modelled.
    glitch_threshold_deg_s : float
        A joint angle changing faster than this (°/s) between consecutive frames is a
        tracking glitch (:mod:`aedmp.data.glitches`).
    glitch_max_s : float
        Fast transitions of one channel at most this far apart (s) form one glitch.
    glitch_repair : {"none", "interpolate"}
        ``none`` = the data as CMU has it (the paper's); ``interpolate`` = every glitch
        replaced by the straight line between the good frames either side.
    """

    frames: int = 70
    segmentation: str = "window"
    window_frames: int = 210
    start_frame: int = 0
    segments_per_trial: int = 1
    variance_threshold: float = 1e-10
    glitch_threshold_deg_s: float = 6000.0
    glitch_max_s: float = 0.25
    glitch_repair: str = "none"


#: k of III-D (config ``imputation.steps``).
DEFAULT_IMPUTATION_STEPS = 4
#: Frames of the F-frame grid observed before a gap (III-E, config
#: ``experiments.missing_section_observed``: 10 of 70), and how the gap is filled
#: (``experiments.missing_section_method``).
DEFAULT_OBSERVED_FRAMES = 10
DEFAULT_GAP_FILL_METHOD = "nearest_shifted"


#: λ of eq. 9 and η of eq. 10 (config ``training.lambda_forcing`` / ``training.eta_sparse``).
DEFAULT_LAMBDA_FORCING = 1e-8
DEFAULT_ETA_SPARSE = 1.0


@dataclass(frozen=True)
class VAEDMPSettings(_Settings):
    """VAE-DMP (config key ``vaedmp``): the probabilistic AE-DMP of ``aedmp.models.vaedmp``.

    β, λ and the epochs were chosen on the walking training data by ``benchmarks/search_vaedmp.py``.

    Parameters
    ----------
    beta : float
        Weight of KL(q(y|x) ‖ N(0, I)), summed over frames and latent units.
    lambda_forcing : float
        λ of the forcing residual (as eq. 9).
    pretrain_epochs, pretrain_lr : int, float
        Plain-VAE pre-training on every frame (full batch, cosine-annealed Adam).
    finetune_epochs, finetune_lr : int, float
        Joint training (whole sequences per update, cosine-annealed Adam).
    n_samples : int
        Movements drawn from each model's predictive (per model seed and source step).
    sample_seed : int
        Seed of those draws.
    """

    beta: float = 1e-2
    lambda_forcing: float = 1e-8
    pretrain_epochs: int = 1000
    pretrain_lr: float = 1e-2
    finetune_epochs: int = 600
    finetune_lr: float = 1e-3
    n_samples: int = 8
    sample_seed: int = 0

    def __post_init__(self) -> None:
        for name in ("beta", "lambda_forcing", "pretrain_lr", "finetune_lr"):
            object.__setattr__(self, name, float(getattr(self, name)))
        for name in ("pretrain_epochs", "finetune_epochs", "n_samples", "sample_seed"):
            object.__setattr__(self, name, int(getattr(self, name)))


__all__ = [
    "AutoencoderSettings",
    "DMPSettings",
    "FinetuneSettings",
    "PreprocessSettings",
    "PretrainSettings",
    "VAEDMPSettings",
]
