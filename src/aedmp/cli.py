"""Command-line interface: ``aedmp <subcommand> ...``.

Adding a subcommand takes one function: ``def run_NAME(args) -> int`` (the exit status),
decorated with :func:`command` (its name, help, description and arguments), which
registers it in :data:`COMMANDS`.

Exit status: 0 on success, 2 on bad input (unparsable files, missing files, files that
are not regular files, a checkpoint or dataset that is not one) as well as on usage errors
(argparse's convention); the one-line message goes to stderr and no partial output is
left behind. An output path that exists and is not a regular file (a device, FIFO,
directory or symbolic link) is never replaced.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from importlib import metadata
from pathlib import Path

from aedmp.atomic import atomic_path
from aedmp.data.download import CMU_BASE_URL, DEFAULT_DEST_ROOT
from aedmp.data.errors import InputFileError, ParseError

# Standard library only, so that `aedmp --help` pays for no numpy or torch; the handlers
# import the rest.
from aedmp.settings import (
    DEFAULT_IMPUTATION_STEPS,
    AutoencoderSettings,
    FinetuneSettings,
    PreprocessSettings,
    PretrainSettings,
)

EXIT_OK = 0
EXIT_BAD_INPUT = 2


def _fail(args: argparse.Namespace, message) -> int:
    """Report a bad input of ``aedmp COMMAND`` in one line on stderr; the exit status."""
    print(f"aedmp {args.command}: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _number(convert: Callable[[str], float], valid: Callable[[float], bool], expected: str):
    """An argparse type: ``convert(text)`` where ``valid`` holds, else "expected …"."""

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not valid(value):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return value

    return parse


_positive_int = _number(int, lambda value: value >= 1, "a positive integer")
_positive_float = _number(float, lambda value: 0 < value < float("inf"), "a positive number")
_finite_float = _number(float, lambda value: abs(value) < float("inf"), "a finite number")


def _frame_ranges(text: str) -> list[tuple[int, int]]:
    """``FIRST:LAST[,FIRST:LAST...]`` in AMC frame numbers (1-based, inclusive) → 0-based
    half-open ``(start, stop)`` pairs."""
    ranges = []
    for part in text.split(","):
        first, sep, last = part.strip().partition(":")
        if not (sep and first.isdigit() and last.isdigit()) or not 1 <= int(first) <= int(last):
            raise argparse.ArgumentTypeError(
                f"expected FIRST:LAST with AMC frame numbers 1 <= FIRST <= LAST, got {part!r}"
            )
        ranges.append((int(first) - 1, int(last)))
    return ranges


#: One ``add_argument`` call: the flags and the keyword arguments.
Argument = tuple[list[str], dict]


def _arg(flags: str, help: str, **options) -> Argument:
    """One ``add_argument(*flags.split(), help=help, **options)`` of a :func:`command`."""
    return flags.split(), {"help": help, **options}


def _output(metavar: str, what: str = "AMC file") -> Argument:
    """The ``-o/--output`` argument (required) of a command that writes one file."""
    return _arg("-o --output", f"{what} to write (atomically)", required=True, metavar=metavar)


def _model_data_arguments(kinds: str, data_help: str) -> list[Argument]:
    """--model, --data and --asf of the commands that read :func:`_model_data_skeleton`."""
    return [
        _arg(
            "--model",
            f"{kinds} model file (the workflow's or aedmp fit's)",
            required=True,
            metavar="M",
        ),
        _arg("--data", data_help, metavar="D.npz"),
        _arg("--asf", "the subject's ASF file (default: the model's skeleton)", metavar="S.asf"),
    ]


#: IN.amc, --model, --asf, --fps and -o of every command that works on a recording.
_RECORDING_ARGUMENTS = [
    _arg("amc", "the recording (AMC motion file)", metavar="IN.amc"),
    _arg("--model", "model file (aedmp fit)", required=True, metavar="M"),
    _arg(
        "--asf",
        "the recording's ASF skeleton (default: the model's training skeleton)",
        metavar="S.asf",
    ),
    _arg(
        "--fps",
        "the recording's frames per second (default: the model's training rate)",
        type=_positive_float,
        metavar="HZ",
    ),
    _output("OUT.amc"),
]


#: Every subcommand, in ``aedmp --help``'s order: ``(name, handler, help, description,
#: arguments)``, filled by :func:`command`.
COMMANDS: list[tuple[str, Callable[[argparse.Namespace], int], str, str, tuple[Argument, ...]]] = []


def command(name: str, help: str, description: str, *arguments: Argument):
    """Register the decorated ``run_NAME(args) -> exit status`` as ``aedmp NAME`` with the
    ``add_argument`` calls ``arguments`` (:func:`_arg`)."""

    def register(handler: Callable[[argparse.Namespace], int]):
        COMMANDS.append((name, handler, help, description, arguments))
        return handler

    return register


def _format_row(values) -> str:
    # repr() is the shortest text that reads back as the same float64, so the CSV
    # carries the AMC numbers unchanged (4.40047 stays "4.40047").
    return ",".join(map(repr, values))


def _manifest_frames(manifest_path: str, amc_path: str) -> int:
    """The manifest's frame count for the trial the AMC file is named after (``35_01.amc``).

    Raises ParseError when the manifest has no frame count for that trial.
    """
    from aedmp.data.manifest import load_manifest, split_trial_id

    manifest = load_manifest(manifest_path)
    stem = Path(amc_path).stem
    try:
        entry = manifest.get(split_trial_id(stem))
    except ValueError:
        entry = None
    if entry is None or entry.frames is None:
        raise ParseError(
            manifest_path,
            None,
            f"a frame count for trial {stem!r} (--manifest checks a file named after its "
            "CMU trial, e.g. 35_01.amc)",
            None if entry is None else "'-' (unknown)",
        )
    return entry.frames


@command(
    "convert",
    "convert an AMC trial to CSV (one row per frame, one column per channel)",
    "Parse TRIAL.amc against its subject's ASF and write the frames as CSV: "
    "a header of channel names (bone.dof, in the AMC's order) and one row per frame, "
    "values in file units (degrees for angles, ASF length units for root.tx/ty/tz).",
    _arg("amc", "AMC motion file", metavar="TRIAL.amc"),
    _arg("--asf", "the subject's ASF skeleton file", required=True, metavar="SUBJECT.asf"),
    _arg(
        "--manifest",
        "check the frame count against this manifest (config/manifest.tsv), which must "
        "know the trial the AMC file is named after: catches a file cut at a frame boundary",
        metavar="MANIFEST.tsv",
    ),
    _output("OUT.csv", "CSV file"),
)
def run_convert(args: argparse.Namespace) -> int:
    """Write one AMC trial as CSV: header = channel names, one row per frame, file units."""
    # Imported here so that `aedmp --help` does not pay for numpy.
    from aedmp.data.amc import parse_amc
    from aedmp.data.asf import parse_asf

    expected_frames = None if args.manifest is None else _manifest_frames(args.manifest, args.amc)
    skeleton = parse_asf(args.asf)
    motion = parse_amc(args.amc, skeleton, expected_frames=expected_frames)
    with atomic_path(args.output) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as handle:
            handle.write(",".join(motion.channels) + "\n")
            for row in motion.frames.tolist():
                handle.write(_format_row(row) + "\n")
    return EXIT_OK


def _model_data_skeleton(args: argparse.Namespace):
    """The model file, its dataset (``--data``, else the training data the file carries)
    and skeleton (``--asf``, else the ASF text the data carry)."""
    from aedmp.data.asf import parse_asf, parse_asf_text
    from aedmp.data.preprocess import load_dataset
    from aedmp.models.model_file import ModelFileError, dataset_of, load_model_file

    checkpoint = load_model_file(args.model)
    if args.data is not None:
        dataset = load_dataset(args.data)
    elif "dataset" in checkpoint:
        dataset = dataset_of(checkpoint)
    else:
        raise ModelFileError(f"{args.model}: the model file has no training data: give --data")
    if args.asf is not None:
        skeleton = parse_asf(args.asf)
    elif "skeleton" in dataset.meta:
        text = dataset.meta["skeleton"]["asf_text"]
        skeleton = parse_asf_text(text, source=f"{args.model} (skeleton)")
    else:
        raise ModelFileError(f"{args.model}: no skeleton with the training data: give --asf")
    return checkpoint, dataset, skeleton


@command(
    "export-amc",
    "write a model's reconstruction/generation of a trial as an AMC file",
    "Decode a trained model's version of one dataset sequence of TRIAL and write it as AMC "
    "(angles in degrees, the trial's bone order; root and channels the model does not cover are the "
    "sequence's own). An AE-DMP gives its DMP rollout of the trial's demonstration (a --data other "
    "than the model's own must hold the same sequences), an autoencoder its reconstruction. "
    "--unit U --level L hold latent unit U at L (tanh units) over every frame, as in III-C.",
    *_model_data_arguments(
        "AE-DMP or autoencoder",
        "a dataset (results/data/NAME.npz; default: the model's own training data)",
    ),
    _arg("--trial", "trial id, e.g. 35_01", required=True, metavar="T"),
    _arg("--segment", "which of the trial's sequences (default 0)", type=int, default=0),
    _arg("--unit", "latent unit to set", type=int, metavar="U"),
    _arg("--level", "value of --unit over every frame", type=float, metavar="L"),
    _arg(
        "--source-rate",
        "resample to the source's 120 Hz so that viewers play it at real speed",
        action="store_true",
    ),
    _output("OUT.amc"),
)
def run_export_amc(args: argparse.Namespace) -> int:
    """Write a model's reconstruction (or, with --unit/--level, generation) of a trial as AMC."""
    from aedmp.experiments.amc_export import (
        model_trial_motion,
        resample_to_source_rate,
        window_frames_of,
        write_frames_amc,
    )

    checkpoint, dataset, skeleton = _model_data_skeleton(args)
    try:
        frames, info = model_trial_motion(
            checkpoint, dataset, args.trial, segment=args.segment, unit=args.unit, level=args.level
        )
    except (KeyError, ValueError) as exc:
        return _fail(args, exc.args[0] if isinstance(exc, KeyError) and exc.args else exc)
    grid = f"{frames.shape[0]} frames of the dataset's time grid"
    window = window_frames_of(dataset)
    if args.source_rate:
        if window is None:
            return _fail(args, "--source-rate needs a window-segmented dataset")
        frames = resample_to_source_rate(frames, window)
        grid = "resampled to 120 Hz"
    generated = "" if args.unit is None else f", latent unit {args.unit} held at {args.level}"
    comments = [
        f"aedmp export-amc: {info['kind']} {args.model} on {args.data or dataset.name}, "
        f"trial {args.trial} (sequence {info['sequence_index']}){generated}",
        f"root and non-modelled channels from the trial's sequence; {grid}",
    ]
    write_frames_amc(args.output, frames, dataset.all_channels, skeleton, comments=comments)
    return EXIT_OK


@command(
    "download",
    "fetch one CMU trial (AMC + subject ASF), validate it, write its status JSON",
    "Fetch TRIAL's AMC and its subject's ASF into DEST_ROOT/subjects/NN/, "
    "validated against the manifest (canonical hash, frame count) and by parsing, and "
    "write the status JSON last. Nothing is written when the download fails; an "
    "unavailable trial fails too, unless --skip-unavailable (or "
    "AEDMP_SKIP_UNAVAILABLE=1), which writes an 'unavailable' status instead.",
    _arg("trial", "CMU trial id, e.g. 35_01", metavar="TRIAL"),
    _arg("--status-out", "status file", required=True, type=Path, metavar="STATUS.json"),
    _arg(
        "--dest-root",
        "CMU-layout folder for the AMC and ASF (default: %(default)s)",
        type=Path,
        default=DEFAULT_DEST_ROOT,
    ),
    _arg(
        "--source",
        "folder, file:// or http(s) mirror URL "
        f"(default: $AEDMP_DATA_MIRROR if set, else {CMU_BASE_URL})",
    ),
    _arg(
        "--manifest",
        "manifest of hashes and frame counts (default: %(default)s)",
        type=Path,
        default=Path("config/manifest.tsv"),
    ),
    _arg(
        "--skip-unavailable",
        "write an 'unavailable' status instead of failing when the source lacks TRIAL",
        action="store_true",
    ),
    _arg("--timeout", "socket timeout in seconds (default 30)", type=float, default=30),
    _arg("--retries", "further attempts per file (default 4)", type=int, default=4),
    _arg("--no-progress", "no progress bar on stderr", action="store_true"),
)
def run_download(args: argparse.Namespace) -> int:
    """Fetch one CMU trial into ``--dest-root`` in CMU's layout and write its status JSON.

    :data:`EXIT_OK` also for a trial skipped as unavailable; :data:`EXIT_BAD_INPUT` with a
    one-line message on stderr when the download fails (nothing is written).
    """
    import os

    from aedmp.data.download import MIRROR_ENV_VAR, DownloadError, download_trial_to
    from aedmp.data.manifest import asf_file_name, split_trial_id, subject_dir_name

    env = dict(os.environ)
    if args.source is not None:
        env.pop(MIRROR_ENV_VAR, None)  # a source given on the command line wins
    try:
        subject, trial_id = split_trial_id(args.trial)
        folder = args.dest_root / "subjects" / subject_dir_name(subject)
        status = download_trial_to(
            subject,
            trial_id,
            amc_out=folder / f"{trial_id}.amc",
            asf_out=folder / asf_file_name(subject),
            status_out=args.status_out,
            source=args.source,
            manifest_path=args.manifest,
            skip_unavailable=args.skip_unavailable,
            timeout=args.timeout,
            retries=args.retries,
            progress=not args.no_progress,
            env=env,
        )
    except (DownloadError, ValueError) as exc:  # ValueError: a bad trial id or source
        return _fail(args, exc)
    print(f"{trial_id}: {status['status']}", file=sys.stderr)
    return EXIT_OK


def _load_recording(args: argparse.Namespace):
    from aedmp.api import load_model

    model = load_model(args.model)
    return model, model.read_motion(args.amc, asf=args.asf, frame_rate=args.fps)


def _write_recording(args: argparse.Namespace, model, motion, what: str) -> None:
    window = round(model.window_frames * motion.frame_rate / model.frame_rate_)
    model.write_motion(
        motion,
        args.output,
        asf=args.asf,
        comments=[
            f"aedmp {args.command}: {what}",
            f"model {Path(args.model).name}; recording {args.amc}, {motion.n_frames} frames at "
            f"{motion.frame_rate:g} Hz, windows of {window} frames; root and non-modelled "
            "channels are the recording's",
        ],
    )


@command(
    "fit",
    "train the denoising autoencoder and the AE-DMP on your trials; write one model file",
    "Preprocess TRIAL.amc... as the paper (III-A: radians, unwrapped, windows "
    "resampled to a fixed number of frames, root and near-constant channels dropped, "
    "normalised), train the denoising autoencoder (eq. 2) and the AE-DMP (eq. 9) with the "
    "project's settings, and write one model file holding both networks, the "
    "normalisation, the channels, the skeleton, the settings, the training trials and the "
    "software versions. Every non-overlapping window of a trial is a demonstration.",
    _arg("amc", "training trials (AMC)", nargs="+", metavar="TRIAL.amc"),
    _arg("--asf", "their ASF skeleton file", required=True, metavar="S.asf"),
    _output("M", "model file"),
    _arg(
        "--frames",
        "frames per window after resampling (default %(default)s, the paper's)",
        type=_positive_int,
        default=PreprocessSettings.frames,
    ),
    _arg(
        "--window",
        "recording frames per window (default %(default)s = 1.75 s at 120 Hz, the workflow's)",
        type=_positive_int,
        default=PreprocessSettings.window_frames,
    ),
    _arg(
        "--windows-per-trial",
        "at most N windows from the start of each trial (default: every window that fits)",
        type=_positive_int,
        metavar="N",
    ),
    _arg(
        "--latent",
        "latent units (default %(default)s)",
        type=_positive_int,
        default=AutoencoderSettings().hidden[-1],
    ),
    _arg(
        "--pretrain-epochs",
        "denoising-autoencoder epochs (default %(default)s)",
        type=_positive_int,
        default=PretrainSettings().epochs,
        metavar="N",
    ),
    _arg(
        "--finetune-epochs",
        "AE-DMP epochs (default %(default)s)",
        type=_positive_int,
        default=FinetuneSettings().epochs,
        metavar="N",
    ),
    _arg("--seed", "seed of every draw (default 0)", type=int, default=0),
    _arg(
        "--device",
        "where to train (default auto: CUDA if present)",
        choices=("auto", "cpu", "cuda"),
        default="auto",
    ),
    _arg(
        "--fps",
        "the trials' frames per second (default 120, CMU's)",
        type=_positive_float,
        metavar="HZ",
    ),
    _arg("--quiet", "nothing on stderr but errors", action="store_true"),
)
def run_fit(args: argparse.Namespace) -> int:
    """Train a model on the given trials and write the model file."""
    from aedmp.api import AEDMPModel

    # the options named as AEDMPModel's parameters (--window is window_frames)
    same = ("frames", "windows_per_trial", "latent", "pretrain_epochs", "finetune_epochs")
    model = AEDMPModel(
        **{name: getattr(args, name) for name in (*same, "seed", "device")},
        window_frames=args.window,
    )
    if not args.quiet:
        print(
            f"aedmp fit: {len(args.amc)} trial(s); pre-training {args.pretrain_epochs} epochs, "
            f"AE-DMP {args.finetune_epochs} epochs",
            file=sys.stderr,
        )
    rate = {} if args.fps is None else {"frame_rate": args.fps}
    model.fit(args.amc, asf=args.asf, progress=not args.quiet, **rate)
    model.save(args.output)
    if not args.quiet:
        stages = model.info_["training"]
        print(
            f"aedmp fit: wrote {args.output}: {len(model.channels_)} channels, "
            f"{model.train_sequences_.shape[0]} windows of {model.window_frames} frames; final "
            "reconstruction loss "
            f"{stages['pretrain']['final_losses']['reconstruction']:.4g} (autoencoder), "
            f"{stages['finetune']['final_losses']['reconstruction']:.4g} (AE-DMP)",
            file=sys.stderr,
        )
    return EXIT_OK


@command(
    "reconstruct",
    "write the model's version of a recording (every window) as AMC",
    "Every window of IN.amc encoded, a DMP fitted in the latent space, rolled "
    "out and decoded; root and non-modelled channels are the recording's own.",
    *_RECORDING_ARGUMENTS,
)
def run_reconstruct(args: argparse.Namespace) -> int:
    """Write the model's version of a recording."""
    model, motion = _load_recording(args)
    _write_recording(args, model, model.reconstruct(motion), "the AE-DMP's version of every window")
    return EXIT_OK


@command(
    "impute",
    "fill missing joints (--missing) or a gap of frames (--missing-frames) of a recording",
    "--missing: the named bones (or bone.dof channels) are missing in every "
    "frame and are imputed frame by frame by the denoising autoencoder (III-D: start at "
    "the training mean, --steps passes, the observed joints never change). "
    "--missing-frames FIRST:LAST: those frames (AMC frame numbers, inclusive) are missing "
    "entirely; the modelled channels are filled by the AE-DMP from the frames before the "
    "gap (III-E), the root and other channels interpolated linearly across it; every other "
    "frame is written unchanged. The missing values in IN.amc are ignored.",
    *_RECORDING_ARGUMENTS,
    _arg("--missing", "missing bones or channels, e.g. rfemur,rtibia", metavar="BONE,..."),
    _arg(
        "--missing-frames",
        "missing frames, AMC frame numbers (1-based, inclusive), e.g. 120:180",
        type=_frame_ranges,
        metavar="FIRST:LAST[,...]",
    ),
    _arg(
        "--steps",
        "denoising passes for --missing (default %(default)s, the paper's k)",
        type=_positive_int,
        default=DEFAULT_IMPUTATION_STEPS,
    ),
)
def run_impute(args: argparse.Namespace) -> int:
    """Fill missing joints and/or gaps of frames of a recording."""
    if not args.missing and not args.missing_frames:
        return _fail(args, "give --missing and/or --missing-frames")
    missing = [name for name in (args.missing or "").split(",") if name.strip()]
    model, motion = _load_recording(args)
    filled = model.impute(motion, missing=missing, gaps=args.missing_frames or (), steps=args.steps)
    what = []
    if missing:
        what.append(f"{', '.join(missing)} imputed by the denoising chain (III-D)")
    if args.missing_frames:
        spans = ", ".join(f"{a + 1}-{b}" for a, b in args.missing_frames)
        what.append(f"frames {spans} filled by the AE-DMP (III-E)")
    _write_recording(args, model, filled, "; ".join(what))
    return EXIT_OK


@command(
    "goal",
    "steer a recording's movement to another recording's final pose (III-F)",
    "The model's version of IN.amc (as aedmp reconstruct) with the last "
    "window's latent DMP goal moved towards the encoded final pose of OTHER.amc: "
    "--fraction 0 gives the reconstruction, 1 the other pose as goal.",
    *_RECORDING_ARGUMENTS,
    _arg("--goal-from", "recording whose final pose to reach", required=True, metavar="OTHER.amc"),
    _arg("--goal-asf", "OTHER.amc's ASF skeleton (default: as --asf)", metavar="S.asf"),
    _arg(
        "--fraction",
        "how far to move the goal: 0 = unchanged, 1 = the other pose (default 1)",
        type=_finite_float,
        default=1.0,
    ),
)
def run_goal(args: argparse.Namespace) -> int:
    """Steer a recording's last window to another recording's final pose."""
    model, motion = _load_recording(args)
    other = model.read_motion(args.goal_from, asf=args.goal_asf or args.asf, frame_rate=args.fps)
    steered = model.steer(motion, other, args.fraction)
    _write_recording(
        args,
        model,
        steered,
        f"last window's DMP goal moved {args.fraction:g} of the way to the final pose of "
        f"{args.goal_from} (III-F)",
    )
    return EXIT_OK


def _stage_line(stage: str, record: dict) -> str:
    settings, losses = record.get("settings", {}), record.get("final_losses", {})
    # a stage's epochs are settings[stage]["epochs"], but VAE-DMP's are its finetune_epochs
    section = settings.get(stage, {})
    epochs = section.get("finetune_epochs" if stage == "vaedmp" else "epochs")
    shown = losses.get("finetune", losses) if stage == "vaedmp" else losses
    terms = ", ".join(f"{k} {v:.4g}" for k, v in shown.items() if isinstance(v, float))
    return (
        f"{stage}: seed {record.get('seed', '?')}, {epochs or '?'} epochs; final losses: "
        f"{terms or 'not recorded'}"
    )


def _network_line(info: dict) -> str:
    net = info["network"]
    init = net.get("autoencoder_init") or net.get("vae_init") or net.get("init") or {}
    layers = "-".join(map(str, [init.get("n_inputs", "?"), *init.get("hidden", [])]))
    line = f"{info['kind']}: tied tanh {layers}"
    if "masking_p" in init:
        line += f", masking p {init['masking_p']:g}"
    dmp = net.get("dmp")
    if dmp:
        line += (
            f"; DMP {dmp['n_kernels']} kernels, alpha_z {dmp['alpha_z']:g}, forcing "
            f"{dmp['forcing']}, {net.get('n_demos', '?')} demonstrations"
        )
    for key, name in (("lambda_forcing", "lambda"), ("eta_sparse", "eta"), ("beta", "beta")):
        if key in net:
            line += f", {name} {net[key]:g}"
    return line


@command(
    "info",
    "what a model file holds",
    "Print a model file's skeleton, channels, settings, training trials, "
    "losses and software versions.",
    _arg("model", "model file (aedmp fit or the workflow)", metavar="M"),
    _arg("--json", "everything, as JSON", action="store_true"),
)
def run_info(args: argparse.Namespace) -> int:
    """Print what a model file holds (from ``aedmp fit`` or the workflow, any kind)."""
    import json

    from aedmp.models.model_file import describe, load_model_file

    info = describe(load_model_file(args.model))
    if args.json:
        print(json.dumps(info, indent=2, sort_keys=True))
        return EXIT_OK
    soft = info["software"]
    lines = [
        f"{args.model}: aedmp model file, format version {info['format_version']} "
        f"(aedmp {soft.get('aedmp')}, torch {soft.get('torch')}, numpy {soft.get('numpy')}, "
        f"Python {soft.get('python')})",
        _network_line(info),
    ]
    if "channels" in info:
        seg, dropped = info["segmentation"], info["dropped_channels"]
        rate = float(seg.get("source_frame_rate_hz", 120.0))
        skeleton = info["skeleton"]
        lines += [
            f"skeleton: {skeleton.get('name', '?')} from {skeleton.get('file', '?')}; {rate:g} Hz",
            f"windows: {seg['window_frames']} frames ({seg['window_frames'] / rate:.2f} s) "
            f"resampled to {info['frames']}"
            if seg.get("mode") == "window"
            else f"sequences: whole trials resampled to {info['frames']} frames",
            f"channels: {len(info['channels'])} modelled; not modelled: "
            f"{', '.join(dropped['root'] + list(dropped['low_variance']))}",
            f"training data: {info['dataset']}, {info['n_sequences']} windows from "
            f"{len(info['training_trials'])} trials: "
            + ", ".join(
                f"{t['trial']} ({t['frames']} frames, {t['windows']} window"
                + ("s)" if t["windows"] != 1 else ")")
                for t in info["training_trials"]
            ),
        ]
    else:
        lines.append("training data: not in this file")
    lines += [_stage_line(stage, record) for stage, record in info["training"].items()]
    print("\n".join(lines))
    return EXIT_OK


@command(
    "update-readme",
    "regenerate the README's results summary from results/REPORT.md",
    "Copy the Table I and reading-study sections of the generated report into "
    "the README, and with --studies the other study sections into that file, between "
    "their results markers.",
    _arg("--report", "the generated report", default="results/REPORT.md"),
    _arg("--readme", "the README to update", default="README.md"),
    _arg("--studies", "also update this file's block (docs/studies.md)"),
)
def run_update_readme(args: argparse.Namespace) -> int:
    """Replace the README's generated results block by the report's summary sections, and
    with ``--studies`` the block of docs/studies.md by the report's study sections."""

    from aedmp.atomic import write_text_atomic
    from aedmp.report import README_SECTIONS, STUDIES_SECTIONS, report_sections, splice_readme

    report = Path(args.report).read_text(encoding="utf-8")
    targets = [(Path(args.readme), README_SECTIONS)]
    if args.studies:
        targets.append((Path(args.studies), STUDIES_SECTIONS))
    spliced = []
    for path, sections in targets:
        try:
            text = splice_readme(
                path.read_text(encoding="utf-8"), report_sections(report, sections)
            )
        except ValueError as exc:
            raise InputFileError(f"{path}: {exc}") from None
        spliced.append((path, text))
    for path, text in spliced:  # nothing is written unless every file has its markers
        write_text_atomic(path, text)
    return EXIT_OK


@command(
    "sample",
    "draw new movements from a VAE-DMP's (or AE-DMP's) predictive as AMC files",
    "Draw N movements from the model's predictive distribution with nothing "
    "observed (aedmp.experiments.vaedmp_calibration, the workflow's vaedmp_samples): DMP "
    "parameters (forcing weights, start, initial velocity, goal offset) from the Gaussian "
    "over the training demonstrations' (parameters) or from a mixture centred on each of "
    "them (mixture), rolled out in the latent space, latent noise (latent; VAE-DMP only: "
    "an AE-DMP has no latent posterior), decoded, joint-space noise (observation). Writes "
    "OUTPUT_DIR/PREFIX{k}.amc (angles in degrees; the root and channels the model does not "
    "cover at the training frames' mean). The training data and skeleton come with the "
    "model file; --data and --asf replace them.",
    *_model_data_arguments(
        "VAE-DMP or AE-DMP", "its training dataset (default: the one it carries)"
    ),
    _arg("-n", "movements to draw (default 5)", type=_positive_int, default=5),
    _arg("--seed", "seed of the draws (default 0)", type=int, default=0),
    _arg(
        "--sources",
        "sources of uncertainty switched on, of parameters,mixture,latent,observation "
        "(parameters required; default: every one the model has but observation, whose "
        "noise is independent per frame and makes a draw far jerkier than a recording)",
        metavar="S,...",
    ),
    _arg("--prefix", "file name prefix", default="vaedmp_sample_"),
    _arg("--source-rate", "resample to the source's 120 Hz", action="store_true"),
    _arg("-o --output-dir", "folder for the AMC files", required=True, type=Path, metavar="DIR"),
)
def run_sample(args: argparse.Namespace) -> int:
    """Draw movements from a model's predictive (nothing observed) and write them as AMC."""
    from aedmp.dmp import DMPSettings
    from aedmp.experiments.vaedmp import sampling_model, write_sample_amc
    from aedmp.experiments.vaedmp_calibration import movement_sources, sample_movements

    checkpoint, dataset, skeleton = _model_data_skeleton(args)
    kind = checkpoint["kind"]
    try:
        if kind == "autoencoder":
            raise ValueError("an autoencoder has no DMP weights: give a vaedmp or aedmp model")
        model = sampling_model(kind, checkpoint, dataset, DMPSettings(**checkpoint["dmp"]))
        sources = movement_sources(model) if args.sources is None else args.sources.split(",")
        samples = sample_movements(model, dataset.sequences, args.n, args.seed, sources)
        args.output_dir.mkdir(parents=True, exist_ok=True)
        paths = [args.output_dir / f"{args.prefix}{k}.amc" for k in range(args.n)]
        write_sample_amc(
            paths,
            dataset.to_radians(samples),
            dataset,
            skeleton,
            source_rate=args.source_rate,
            note=f"{kind} predictive ({', '.join(sources)}) of {args.model} on "
            f"{args.data or dataset.name}, seed {args.seed}",
        )
    except ValueError as exc:
        return _fail(args, exc)
    for path in paths:
        print(path)
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="aedmp", description="AE-DMP reproduction on CMU mocap")
    # The installed distribution's version (pyproject.toml reads it from aedmp.__version__,
    # so the two agree unless the package was edited without reinstalling).
    parser.add_argument("--version", action="version", version=f"aedmp {metadata.version('aedmp')}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, handler, help, description, arguments in COMMANDS:
        subcommand = subparsers.add_parser(name, help=help, description=description)
        for flags, options in arguments:
            subcommand.add_argument(*flags, **options)
        subcommand.set_defaults(handler=handler)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except (ParseError, InputFileError) as exc:
        print(f"aedmp {args.command}: error: {exc}", file=sys.stderr)
    except OSError as exc:
        # Missing/unreadable input or unwritable output; strerror plus the file name.
        name = f": {exc.filename}" if exc.filename else ""
        print(f"aedmp {args.command}: error: {exc.strerror or exc}{name}", file=sys.stderr)
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
