"""`aedmp fit / reconstruct / impute / goal / info` and the Python API, end to end on real
CMU files (issue 15). One model per module, fitted with few epochs on four walking trials
of subject 35 (35_01-04); 35_05 is the recording it never saw."""

from __future__ import annotations

import contextlib
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from aedmp.cli import main
from aedmp.data.amc import Motion, parse_amc
from aedmp.data.asf import parse_asf

TRAIN = ("35_01", "35_02", "35_03", "35_04")
TEST = "35_05"
RIGHT_LEG = ("rfemur", "rtibia")
SRC = Path(__file__).resolve().parents[1] / "src"


def _subject(mirror: Path) -> Path:
    return mirror / "subjects" / "35"


def _angle_error(a_deg: np.ndarray, b_deg: np.ndarray) -> np.ndarray:
    """Squared difference in rad² of angles in degrees, modulo 2π."""
    d = np.deg2rad(np.asarray(a_deg) - np.asarray(b_deg))
    return ((d + np.pi) % (2 * np.pi) - np.pi) ** 2


def _write(path: Path, frames: np.ndarray, channels) -> Path:
    """An AMC file (degrees) of frames (T, C), values by repr: exact, independent of aedmp."""
    bones = list(dict.fromkeys(c.split(".")[0] for c in channels))
    lines = [":FULLY-SPECIFIED", ":DEGREES"]
    for number, row in enumerate(np.asarray(frames).tolist(), start=1):
        lines.append(str(number))
        for bone in bones:
            values = [v for v, c in zip(row, channels) if c.split(".")[0] == bone]
            lines.append(bone + " " + " ".join(map(repr, values)))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _run(args: list[str]) -> tuple[int, str]:
    """``aedmp ARGS`` in-process; (exit status, stderr)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        status = main([str(a) for a in args])
    return status, err.getvalue()


@pytest.fixture(scope="module")
def skeleton(mirror):
    return parse_asf(_subject(mirror) / "35.asf")


@pytest.fixture(scope="module")
def truth(mirror, skeleton) -> Motion:
    return parse_amc(_subject(mirror) / f"{TEST}.amc", skeleton)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory, mirror) -> Path:
    folder = _subject(mirror)
    out = tmp_path_factory.mktemp("model") / "walk.aedmp"
    status, err = _run(
        ["fit", *(folder / f"{t}.amc" for t in TRAIN), "--asf", folder / "35.asf", "-o", out]
        + ["--pretrain-epochs", 150, "--finetune-epochs", 30, "--quiet"]
    )
    assert status == 0, err
    assert err == ""  # --quiet: no progress bars, no summary
    return out


@pytest.fixture(scope="module")
def info(model_file) -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["info", str(model_file), "--json"]) == 0
    return json.loads(out.getvalue())


def test_model_file_is_plain_data_and_describes_itself(model_file, info, capsys) -> None:
    state = torch.load(model_file, weights_only=True)  # tensors and plain values only
    assert state["format"] == "aedmp-model" and state["format_version"] == 2
    assert state["kind"] == "aedmp" and state["denoising_autoencoder"]["kind"] == "autoencoder"
    assert [t["trial"] for t in info["training_trials"]] == list(TRAIN)
    # 358, 406, 427, 433 frames: one, one, two, two non-overlapping 210-frame windows
    assert [t["windows"] for t in info["training_trials"]] == [1, 1, 2, 2]
    assert info["n_sequences"] == 6
    assert state["dataset"]["arrays"]["sequences"].shape == (6, 70, 50)
    assert len(info["channels"]) == 50
    assert info["dropped_channels"]["root"] == [
        f"root.{d}" for d in ("tx", "ty", "tz", "rx", "ry", "rz")
    ]
    assert sorted(info["dropped_channels"]["low_variance"]) == sorted(
        f"{s}{b}" for s in "lr" for b in ("clavicle.ry", "clavicle.rz", "fingers.rx")
    )
    assert info["skeleton"]["file"] == "35.asf" and "asf_text" not in info["skeleton"]
    assert info["software"]["torch"] == str(torch.__version__)
    assert info["training"]["pretrain"]["settings"]["pretrain"]["epochs"] == 150
    assert info["training"]["finetune"]["settings"]["finetune"]["epochs"] == 30
    assert main(["info", str(model_file)]) == 0
    text = capsys.readouterr().out
    assert "format version 2" in text and "35_03 (427 frames, 2 windows)" in text
    assert "pretrain: seed 0, 150 epochs" in text and "finetune: seed 0, 30 epochs" in text


def test_impute_right_leg_beats_the_channel_mean(
    tmp_path, mirror, skeleton, truth, model_file
) -> None:
    leg = [i for i, c in enumerate(truth.channels) if c.split(".")[0] in RIGHT_LEG]
    assert len(leg) == 4  # rfemur rx ry rz, rtibia rx
    dropout = truth.frames.copy()
    dropout[:, leg] = 0.0  # the recording's values of missing joints are ignored
    given = _write(tmp_path / "dropout.amc", dropout, truth.channels)
    out = tmp_path / "imputed.amc"
    status, err = _run(
        ["impute", given, "--model", model_file, "--missing", "rfemur,rtibia"] + ["-o", out]
    )
    assert status == 0, err
    filled = parse_amc(out, skeleton)
    assert filled.n_frames == truth.n_frames and filled.channels == truth.channels
    others = np.setdiff1d(np.arange(len(truth.channels)), leg)
    assert np.array_equal(filled.frames[:, others], truth.frames[:, others])
    # The reference: each channel's mean over every frame of the training trials.
    train = np.concatenate(
        [parse_amc(_subject(mirror) / f"{t}.amc", skeleton).frames for t in TRAIN]
    )
    mean_error = _angle_error(train.mean(axis=0)[leg], truth.frames[:, leg]).mean()
    dae_error = _angle_error(filled.frames[:, leg], truth.frames[:, leg]).mean()
    assert dae_error < 0.5 * mean_error, (dae_error, mean_error)


def test_missing_frames_fill_exactly_the_gap(tmp_path, skeleton, truth, model_file, info) -> None:
    first, last = 120, 180  # AMC frame numbers, inclusive
    gap = np.arange(first - 1, last)  # 0-based rows
    dropout = truth.frames.copy()
    dropout[gap] = 0.0  # every channel lost, the root too
    given = _write(tmp_path / "gap.amc", dropout, truth.channels)
    out = tmp_path / "filled.amc"
    status, err = _run(
        ["impute", given, "--model", model_file, "--missing-frames", f"{first}:{last}", "-o", out]
    )
    assert status == 0, err
    filled = parse_amc(out, skeleton)
    assert filled.n_frames == truth.n_frames
    outside = np.setdiff1d(np.arange(truth.n_frames), gap)
    assert np.array_equal(filled.frames[outside], truth.frames[outside])
    modelled = [truth.channels.index(c) for c in info["channels"]]
    others = np.setdiff1d(np.arange(len(truth.channels)), modelled)
    # Non-modelled channels (root, clavicles, fingers): straight lines across the gap.
    for c in others:
        line = np.interp(gap, [gap[0] - 1, gap[-1] + 1], truth.frames[[gap[0] - 1, gap[-1] + 1], c])
        np.testing.assert_allclose(
            filled.frames[gap, c], line, atol=2e-6, err_msg=truth.channels[c]
        )
    # Modelled channels: the AE-DMP continuation, nearer the truth than holding the last pose.
    fill_error = _angle_error(
        filled.frames[np.ix_(gap, modelled)], truth.frames[np.ix_(gap, modelled)]
    )
    hold = np.repeat(truth.frames[gap[0] - 1 : gap[0], modelled], gap.size, axis=0)
    hold_error = _angle_error(hold, truth.frames[np.ix_(gap, modelled)])
    assert fill_error.mean() < 0.5 * hold_error.mean(), (fill_error.mean(), hold_error.mean())


def test_goal_fraction_zero_is_the_reconstruction(
    tmp_path, mirror, skeleton, truth, model_file
) -> None:
    given = _subject(mirror) / f"{TEST}.amc"
    other = _subject(mirror) / f"{TRAIN[0]}.amc"
    outputs = {}
    for name, extra in {
        "reconstruct": ["reconstruct"],
        "goal0": ["goal", "--goal-from", other, "--fraction", "0"],
        "goal1": ["goal", "--goal-from", other],
    }.items():
        outputs[name] = tmp_path / f"{name}.amc"
        status, err = _run(
            [extra[0], given, "--model", model_file, *extra[1:], "-o", outputs[name]]
        )
        assert status == 0, err
    rec, goal0, goal1 = (parse_amc(outputs[k], skeleton) for k in ("reconstruct", "goal0", "goal1"))
    assert np.array_equal(goal0.frames, rec.frames)
    root = [i for i, c in enumerate(truth.channels) if c.startswith("root.")]
    assert rec.n_frames == truth.n_frames
    assert np.array_equal(rec.frames[:, root], truth.frames[:, root])  # the recording's root
    assert 0 < _angle_error(rec.frames, truth.frames).mean() < 0.05  # the model's version
    # Only the last window (the final 210 frames) is steered; the frames before are the same.
    start = truth.n_frames - 210
    assert np.array_equal(goal1.frames[:start], rec.frames[:start])
    assert not np.allclose(goal1.frames[-1], rec.frames[-1])


def test_api_matches_the_command_line(tmp_path, truth, model_file) -> None:
    import aedmp

    model = aedmp.load_model(model_file)
    model.save(tmp_path / "copy.aedmp")
    again = aedmp.load_model(tmp_path / "copy.aedmp")
    assert again.describe() == model.describe()
    assert np.array_equal(again.reconstruct(truth).frames, model.reconstruct(truth).frames)
    imputed = model.impute(truth, missing=["rfemur.rx", "rtibia"])
    changed = np.flatnonzero((imputed.frames != truth.frames).any(axis=0))
    assert [truth.channels[c] for c in changed] == ["rfemur.rx", "rtibia.rx"]
    assert np.array_equal(model.steer(truth, truth, 0.0).frames, model.reconstruct(truth).frames)
    # A pose given as one frame: the last frame of the recording itself.
    from_frame = model.steer(truth, truth.frames[-1], 1.0)
    from_motion = model.steer(truth, truth, 1.0)
    np.testing.assert_allclose(from_frame.frames, from_motion.frames, atol=1e-9)


def _other_skeleton(tmp_path: Path, mirror: Path, truth: Motion) -> tuple[Path, Path]:
    """An ASF whose rfemur has only rx, and 35_05 written for it."""
    text = (_subject(mirror) / "35.asf").read_text(encoding="utf-8")
    text, n = re.subn(
        r"(name rfemur.*?)dof rx ry rz(\s*)limits \(-160\.0 20\.0\)\s*\(-70\.0 70\.0\)\s*\(-70\.0 60\.0\)",
        r"\1dof rx\2limits (-160.0 20.0)",
        text,
        flags=re.S,
    )
    assert n == 1
    asf = tmp_path / "other.asf"
    asf.write_text(text, encoding="utf-8")
    keep = [i for i, c in enumerate(truth.channels) if c not in ("rfemur.ry", "rfemur.rz")]
    amc = _write(tmp_path / "other.amc", truth.frames[:, keep], [truth.channels[i] for i in keep])
    return asf, amc


def test_bad_inputs_exit_2_with_one_line(tmp_path, mirror, skeleton, truth, model_file) -> None:
    given = _subject(mirror) / f"{TEST}.amc"
    state = torch.load(model_file, weights_only=True)
    checkpoint = tmp_path / "autoencoder.pt"
    torch.save(state["denoising_autoencoder"], checkpoint)  # a model file of kind 'autoencoder'
    truncated = tmp_path / "truncated.aedmp"
    truncated.write_bytes(model_file.read_bytes()[: model_file.stat().st_size // 2])
    newer = tmp_path / "newer.aedmp"
    torch.save({**state, "format_version": 3}, newer)
    asf, other_amc = _other_skeleton(tmp_path, mirror, truth)
    short = _write(tmp_path / "short.amc", truth.frames[:100], truth.channels)
    out = tmp_path / "out.amc"
    cases = {
        "checkpoint": (
            ["reconstruct", given, "--model", checkpoint],
            "kind 'autoencoder', expected 'aedmp'",
        ),
        "truncated": (["reconstruct", given, "--model", truncated], "damaged or truncated"),
        "version": (["reconstruct", given, "--model", newer], "format version 3"),
        "skeleton": (
            ["impute", other_amc, "--asf", asf, "--model", model_file, "--missing", "rtibia"],
            "lacks 2 of the model's 50 channels: rfemur.ry, rfemur.rz",
        ),
        "unparsable": (
            ["reconstruct", other_amc, "--model", model_file],
            "give the recording's own with --asf",
        ),
        "short": (["reconstruct", short, "--model", model_file], "needs at least 210 frames"),
        "gap too early": (
            ["impute", given, "--model", model_file, "--missing-frames", "10:40"],
            "needs 29 observed frames before it",
        ),
    }
    for name, (args, expected) in cases.items():
        status, err = _run([*args, "-o", out])
        assert status == 2, (name, err)
        assert err.count("\n") == 1 and expected in err, (name, err)
        assert err.startswith(f"aedmp {args[0]}: error: "), (name, err)
        assert not out.exists(), name


def test_fit_shows_progress_unless_quiet(tmp_path, mirror) -> None:
    folder = _subject(mirror)
    out = tmp_path / "tiny.aedmp"
    status, err = _run(
        ["fit", folder / "35_01.amc", "--asf", folder / "35.asf", "-o", out]
        + ["--pretrain-epochs", 2, "--finetune-epochs", 2, "--seed", 3]
    )
    assert status == 0, err
    assert "pretrain" in err and "finetune" in err and f"wrote {out}" in err
    short = folder / "35_01.amc"
    status, err = _run(["fit", short, "--asf", folder / "35.asf", "-o", out, "--window", 400])
    assert status == 2 and "training trials need at least 400 frames" in err


def test_import_aedmp_stays_cheap() -> None:
    code = "import sys, aedmp; print('torch' in sys.modules, 'numpy' in sys.modules)"
    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(SRC)},
        check=True,
    )
    assert result.stdout.split() == ["False", "False"]


def test_a_fitted_model_samples_and_exports_amc(tmp_path, mirror, skeleton, model_file) -> None:
    """`aedmp fit`'s file is the workflow's format: `sample` and `export-amc` take it with
    neither --data nor --asf (the training data and skeleton travel with it)."""
    import aedmp

    model = aedmp.load_model(model_file)
    status, err = _run(["sample", "--model", model_file, "-n", 3, "-o", tmp_path / "s"])
    assert status == 0, err
    samples = [parse_amc(tmp_path / "s" / f"vaedmp_sample_{k}.amc", skeleton) for k in range(3)]
    modelled = [samples[0].channels.index(c) for c in model.channels_]
    angles = np.stack([m.radians()[:, modelled] for m in samples])  # (3, 70, 50)
    assert angles.shape == (3, 70, 50) and np.isfinite(angles).all()
    assert not np.allclose(angles[0], angles[1])  # three draws, not one movement
    # The draws move like the training windows: within their range, well beyond a still pose.
    train = model.train_sequences_ * model.scale_ + model.offset_
    lo, hi = train.min(axis=(0, 1)), train.max(axis=(0, 1))
    span = hi - lo
    assert ((angles > lo - span) & (angles < hi + span)).mean() > 0.95
    assert angles.std(axis=1).mean() > 0.2 * train.std(axis=1).mean()
    # an AE-DMP has no latent posterior: asking for its noise is refused, in one line
    status, err = _run(["sample", "--model", model_file, "--sources", "parameters,latent",
                        "-o", tmp_path / "l"])  # fmt: skip
    assert status == 2 and "no latent posterior" in err and err.count("\n") == 1

    out = tmp_path / "export.amc"
    status, err = _run(["export-amc", "--model", model_file, "--trial", "35_03", "-o", out])
    assert status == 0, err
    exported = parse_amc(out, skeleton)
    dataset_index = model.info_["training_trials"][:2]  # 35_01, 35_02: one window each
    assert [t["windows"] for t in dataset_index] == [1, 1]
    window = model.train_sequences_[2] * model.scale_ + model.offset_  # 35_03's first
    got = exported.radians()[:, modelled]
    assert got.shape == window.shape
    error = np.sqrt(np.mean((got - window) ** 2))
    mean_error = np.sqrt(np.mean((window - window.mean(axis=0)) ** 2))
    assert error < 0.5 * mean_error, (error, mean_error)


def _bad_model_files(tmp_path: Path, model_file: Path) -> dict[str, tuple[Path, str]]:
    data = model_file.read_bytes()
    corrupt = bytearray(data)
    corrupt[len(data) // 3 : len(data) // 3 + 4096] = bytes(4096)
    paths = {
        name: tmp_path / f"{name}.pt" for name in ("corrupt", "truncated", "foreign", "future")
    }
    paths["corrupt"].write_bytes(bytes(corrupt))
    paths["truncated"].write_bytes(data[: len(data) - 1000])
    torch.save({"weights": torch.zeros(3)}, paths["foreign"])
    state = torch.load(model_file, weights_only=True)
    torch.save({**state, "format_version": 3}, paths["future"])
    return {
        "corrupt": (paths["corrupt"], "damaged or truncated"),
        "truncated": (paths["truncated"], "damaged or truncated"),
        "foreign": (paths["foreign"], "no 'format': 'aedmp-model' entry"),
        "future": (paths["future"], "format version 3; this aedmp"),
    }


def test_a_bad_model_file_is_one_line_and_exit_2_for_every_command(
    tmp_path, mirror, model_file
) -> None:
    given = _subject(mirror) / f"{TEST}.amc"
    out = tmp_path / "out.amc"
    commands = {
        "reconstruct": lambda m: ["reconstruct", given, "--model", m, "-o", out],
        "impute": lambda m: ["impute", given, "--model", m, "--missing", "rtibia", "-o", out],
        "goal": lambda m: ["goal", given, "--model", m, "--goal-from", given, "-o", out],
        "sample": lambda m: ["sample", "--model", m, "-o", tmp_path / "samples"],
        "export-amc": lambda m: ["export-amc", "--model", m, "--trial", "35_01", "-o", out],
        "info": lambda m: ["info", m],
    }
    for case, (path, reason) in _bad_model_files(tmp_path, model_file).items():
        for command, args in commands.items():
            status, err = _run(args(path))
            assert status == 2, (case, command, err)
            assert err.startswith(f"aedmp {command}: error: {path}: "), (case, command, err)
            assert reason in err and err.count("\n") == 1, (case, command, err)
            assert not out.exists() and not (tmp_path / "samples").exists(), (case, command)
