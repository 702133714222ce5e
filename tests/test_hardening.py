"""Hardening against truncated, corrupted and hostile inputs, unsafe outputs and bad configs.

One test (or parametrised group) per defect of issue 14, plus a property-based fuzz of
real CMU files: every corruption is either a clean ParseError or a file that still parses
to the same number of frames (bones) and ends with a line terminator.

Nothing here writes outside ``tmp_path``; the only device node touched is ``/dev/null``,
and only to check that it is refused before anything is written.
"""

from __future__ import annotations

import copy
import errno
import os
import pickle
import signal
import socket
import stat
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aedmp.atomic import (
    NotARegularFileError,
    atomic_path,
    remove_stale_temporaries,
    write_text_atomic,
)
from aedmp.cli import main
from aedmp.config_support import ConfigError, check_config_references
from aedmp.data.amc import parse_amc, parse_amc_text
from aedmp.data.asf import parse_asf, parse_asf_text
from aedmp.data.errors import ParseError, decode_text

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
AMC_TRIAL = "35_01"
AMC_FRAMES = 358  # config/manifest.tsv
FUZZ_TRIAL = "35_21"  # the smallest AMC of the mirror (161 frames)
FUZZ_FRAMES = 161


@pytest.fixture(scope="module")
def asf35(mirror: Path) -> Path:
    return mirror / "subjects/35/35.asf"


@pytest.fixture(scope="module")
def amc35(mirror: Path) -> Path:
    return mirror / f"subjects/35/{AMC_TRIAL}.amc"


@pytest.fixture(scope="module")
def skeleton35(asf35: Path):
    return parse_asf(asf35)


def _temporaries(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.name.endswith(".tmp"))


class _FifoWatchdog:
    """If something opened ``fifo`` for reading, unblock it after ``seconds`` (so that a
    regression fails the test instead of hanging it); ``stop()`` ends the watch early."""

    def __init__(self, fifo: Path, seconds: float = 10.0) -> None:
        self._stopped = threading.Event()
        self._thread = threading.Thread(target=self._watch, args=(fifo, seconds), daemon=True)
        self._thread.start()

    def _watch(self, fifo: Path, seconds: float) -> None:
        if self._stopped.wait(seconds):
            return
        try:
            os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        except OSError:  # ENXIO: nobody is reading, as it should be
            pass

    def stop(self) -> None:
        self._stopped.set()
        self._thread.join()


# ----------------------------------------------------------------------------- 1. truncation


def test_amc_cut_inside_the_last_number_names_the_line(
    tmp_path: Path, amc35: Path, skeleton35
) -> None:
    data = amc35.read_bytes()[:-5]  # `head -c -5`: "-23.3886\r\n" becomes "-23.3"
    cut = tmp_path / "cut.amc"
    cut.write_bytes(data)
    with pytest.raises(ParseError) as info:
        parse_amc(cut, skeleton35)
    assert info.value.line == data.count(b"\n") + 1
    assert info.value.got == "ltoes -23.3"
    assert "file ends inside a line: truncated?" in str(info.value)
    assert str(info.value).startswith(f"{cut}:{info.value.line}: ")


def test_amc_cut_at_a_frame_boundary_is_caught(
    tmp_path: Path, amc35: Path, asf35: Path, skeleton35, capsys: pytest.CaptureFixture[str]
) -> None:
    data = amc35.read_bytes()
    # `head -c 91561`: 114 whole frames and the last line's CR without its LF.
    assert data[:91561].endswith(b"\r")
    with pytest.raises(ParseError, match="file ends inside a line: truncated"):
        parse_amc_text(data[:91561].decode(), skeleton35)
    # Cut exactly after frame 114's last line: a valid AMC, but not the manifest's trial.
    boundary = data.index(b"\r\n115\r\n") + 2
    folder = tmp_path / "cut"
    folder.mkdir()
    cut = folder / f"{AMC_TRIAL}.amc"
    cut.write_bytes(data[:boundary])
    assert parse_amc(cut, skeleton35).n_frames == 114
    with pytest.raises(ParseError) as info:
        parse_amc(cut, skeleton35, expected_frames=AMC_FRAMES)
    assert info.value.got == "114 frames" and f"{AMC_FRAMES} frames" in info.value.expected
    out = tmp_path / "out.csv"
    manifest = REPO / "config/manifest.tsv"
    args = ["convert", str(cut), "--asf", str(asf35), "--manifest", str(manifest), "-o", str(out)]
    assert main(args) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and f"{cut}: expected {AMC_FRAMES} frames" in error
    assert not out.exists()
    # The real file passes the same check.
    args[1] = str(amc35)
    assert main(args) == 0 and len(out.read_text().splitlines()) == 1 + AMC_FRAMES


def test_manifest_check_needs_a_trial_the_manifest_knows(
    tmp_path: Path, amc35: Path, asf35: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    renamed = tmp_path / "my_walk.amc"
    renamed.write_bytes(amc35.read_bytes())
    manifest = REPO / "config/manifest.tsv"
    out = tmp_path / "out.csv"
    argv = ["convert", str(renamed), "--asf", str(asf35), "--manifest", str(manifest)]
    assert main([*argv, "-o", str(out)]) == 2
    assert "a frame count for trial 'my_walk'" in capsys.readouterr().err
    assert not out.exists()


def test_preprocessing_checks_the_recorded_frame_count(
    tmp_path: Path, amc35: Path, asf35: Path
) -> None:
    from aedmp.data.preprocess import SegmentationSettings, build_dataset

    data = amc35.read_bytes()
    cut = tmp_path / f"{AMC_TRIAL}.amc"
    cut.write_bytes(data[: data.index(b"\r\n300\r\n") + 2])  # 299 frames, still > a window
    settings = SegmentationSettings(frames=20, window_frames=60)
    trials = [(AMC_TRIAL, asf35, cut)]
    assert build_dataset("walk", trials, settings, 1e-10).meta["frames_before"] == {AMC_TRIAL: 299}
    with pytest.raises(ParseError, match=f"expected {AMC_FRAMES} frames"):
        build_dataset("walk", trials, settings, 1e-10, expected_frames={AMC_TRIAL: AMC_FRAMES})


def test_asf_cut_inside_the_last_line(asf35: Path) -> None:
    data = asf35.read_bytes()
    with pytest.raises(ParseError, match=r"expected a line terminator .*truncated\?\), got 'en'"):
        parse_asf_text(data[:-3].decode(), source="cut.asf")


@pytest.mark.parametrize("kind", ["amc", "asf"])
def test_byte_order_mark_and_cr_only_line_ends_are_named(
    amc35: Path, asf35: Path, skeleton35, kind: str
) -> None:
    text = (amc35 if kind == "amc" else asf35).read_bytes().decode()

    def parse(content: str):
        if kind == "amc":
            return parse_amc_text(content, skeleton35, source="f")
        return parse_asf_text(content, source="f")

    with pytest.raises(ParseError, match=r"^f:1: expected .*\(the file starts with a BOM\)"):
        parse(decode_text(b"\xef\xbb\xbf" + text.encode(), "f"))
    with pytest.raises(ParseError, match=r"^f: expected LF or CRLF line ends, got 'CR-only"):
        parse(text.replace("\r\n", "\r"))
    parse(text.replace("\r\n", "\n"))  # LF only is fine


def test_fifo_as_input_is_refused_without_opening_it(
    tmp_path: Path, asf35: Path, skeleton35
) -> None:
    fifo = tmp_path / f"{AMC_TRIAL}.amc"
    os.mkfifo(fifo)
    watchdog = _FifoWatchdog(fifo)
    with pytest.raises(NotARegularFileError, match="not a regular file but a FIFO"):
        parse_amc(fifo, skeleton35)
    with pytest.raises(NotARegularFileError):
        parse_asf(fifo)
    done = subprocess.run(
        [sys.executable, "-m", "aedmp.cli", "convert", str(fifo), "--asf", str(asf35)]
        + ["-o", str(tmp_path / "out.csv")],
        env={**os.environ, "PYTHONPATH": str(SRC)},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr == f"aedmp convert: error: not a regular file but a FIFO: {fifo}\n"
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    watchdog.stop()


# ----------------------------------------------------------------------------- 2. outputs


def _symlink_to_file(tmp_path: Path) -> Path:
    real = tmp_path / "real.csv"
    real.write_text("keep\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    return link


def _fifo(tmp_path: Path) -> Path:
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    return fifo


def _directory(tmp_path: Path) -> Path:
    folder = tmp_path / "folder.csv"
    folder.mkdir()
    return folder


@pytest.mark.parametrize(
    ("make", "kind", "still"),
    [
        (_symlink_to_file, "a symbolic link", stat.S_ISLNK),
        (_fifo, "a FIFO", stat.S_ISFIFO),
        (_directory, "a directory", stat.S_ISDIR),
    ],
)
def test_output_that_is_not_a_regular_file_is_never_replaced(
    tmp_path: Path, make, kind: str, still
) -> None:
    target = make(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(NotARegularFileError) as info:
        with atomic_path(target):
            pytest.fail("the body must not run")
    assert info.value.filename == str(target) and kind in str(info.value)
    assert still(os.lstat(target).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no temporary either
    if kind == "a symbolic link":
        assert (tmp_path / "real.csv").read_text() == "keep\n"


def test_dev_null_is_refused_before_anything_is_written() -> None:
    before = {p.name for p in Path("/dev").iterdir() if p.name.startswith(".null.")}
    with pytest.raises(NotARegularFileError, match="a character device"):
        write_text_atomic("/dev/null", "x")
    assert stat.S_ISCHR(os.lstat("/dev/null").st_mode)
    assert {p.name for p in Path("/dev").iterdir() if p.name.startswith(".null.")} == before


def test_cli_output_onto_a_directory_exits_2_naming_it(
    tmp_path: Path, amc35: Path, asf35: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = _directory(tmp_path)
    assert main(["convert", str(amc35), "--asf", str(asf35), "-o", str(target)]) == 2
    error = capsys.readouterr().err
    assert error == (
        "aedmp convert: error: output exists and is a directory, not a regular file; "
        f"not replaced: {target}\n"
    )
    assert target.is_dir() and not any(target.iterdir()) and _temporaries(tmp_path) == []


def test_errors_name_the_output_and_leave_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "x.csv"
    with pytest.raises(OSError) as info:
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            # what a full disk gives a writer of the temporary file
            raise OSError(errno.ENOSPC, "No space left on device", str(tmp))
    assert info.value.filename == str(target) and ".tmp" not in str(info.value)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise ValueError("any other failure")
    assert list(tmp_path.iterdir()) == []


_WRITER = """
import sys, time
from aedmp.atomic import atomic_path
with atomic_path(sys.argv[1]) as tmp:
    tmp.write_text("half")
    print(tmp, flush=True)
    time.sleep(60)
"""


def _default_signal_dispositions() -> None:
    # A non-interactive shell starts background jobs with SIGINT ignored, and an ignored
    # signal stays ignored across exec (Python then installs no KeyboardInterrupt handler):
    # the writer must see SIGINT as a program started from a terminal does, however the
    # test session itself was started.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_writer(target: Path) -> tuple[subprocess.Popen, Path]:
    proc = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(target)],
        env={**os.environ, "PYTHONPATH": str(SRC)},
        stdout=subprocess.PIPE,
        text=True,
        preexec_fn=_default_signal_dispositions,
    )
    tmp = Path(proc.stdout.readline().strip())
    assert tmp.parent == target.parent and tmp.read_text() == "half"
    return proc, tmp


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_temporary_is_removed_on_sigterm_and_sigint(tmp_path: Path, signum: int) -> None:
    target = tmp_path / "x.csv"
    proc, tmp = _start_writer(target)
    proc.send_signal(signum)
    assert proc.wait(timeout=30) == -signum  # still dies of the signal
    proc.stdout.close()
    assert not tmp.exists() and list(tmp_path.iterdir()) == []


def test_temporary_left_by_sigkill_is_removed_by_the_next_write(tmp_path: Path) -> None:
    target = tmp_path / "x.csv"
    proc, stale = _start_writer(target)
    proc.kill()
    proc.wait(timeout=30)
    proc.stdout.close()
    assert stale.exists()  # nothing can clean up after SIGKILL...
    host = socket.gethostname()
    live = target.with_name(f".x.csv.{host}.{os.getpid()}.00000000.tmp")
    other_host = target.with_name(".x.csv.some-other-host.1.00000000.tmp")
    other_target = target.with_name(f".y.csv.{host}.{proc.pid}.00000000.tmp")
    for keep in (live, other_host, other_target):
        keep.write_text("in use")
    write_text_atomic(target, "done\n")  # ...but the next write of the same target does
    assert not stale.exists() and target.read_text() == "done\n"
    assert all(keep.exists() for keep in (live, other_host, other_target))
    assert remove_stale_temporaries(target) == []


def test_mode_follows_the_umask_without_changing_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    previous = os.umask(0o027)
    try:
        monkeypatch.setattr(os, "umask", lambda mask: pytest.fail("process umask changed"))
        write_text_atomic(tmp_path / "x.txt", "x")
    finally:
        monkeypatch.undo()
        os.umask(previous)
    assert stat.S_IMODE(os.stat(tmp_path / "x.txt").st_mode) == 0o640


def test_data_is_fsynced_before_the_rename(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from aedmp.models.model_file import save_model_file

    target = tmp_path / "model.pt"
    synced: list[tuple[str, bool]] = []
    real_fsync = os.fsync

    def recording_fsync(fd: int) -> None:
        synced.append((os.readlink(f"/proc/self/fd/{fd}"), target.exists()))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", recording_fsync)
    save_model_file(target, {"kind": "autoencoder"})
    path, target_existed = synced[0]
    assert path.endswith(".tmp") and Path(path).parent == tmp_path and not target_existed


# ----------------------------------------------------------------------------- 3. config


@pytest.fixture(scope="module")
def validated_config() -> dict:
    from snakemake.utils import validate

    config = yaml.safe_load((REPO / "config/config.yaml").read_text())
    validate(config, str(REPO / "workflow/schemas/config.schema.yaml"), set_default=True)
    return config


def _schema_accepts(config: dict) -> bool:
    from snakemake.exceptions import WorkflowError
    from snakemake.utils import validate

    try:
        validate(copy.deepcopy(config), str(REPO / "workflow/schemas/config.schema.yaml"))
    except WorkflowError:
        return False
    return True


def _merge(config: dict, overrides: dict) -> None:
    """Snakemake's merge of a --configfile: mappings recursively, everything else replaced."""
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(config.get(key), dict):
            _merge(config[key], value)
        else:
            config[key] = value


def test_shipped_configs_pass(validated_config: dict) -> None:
    check_config_references(validated_config)
    ci = copy.deepcopy(validated_config)
    for section, values in yaml.safe_load((REPO / "config/ci.yaml").read_text()).items():
        ci[section].update(values)
    check_config_references(ci)
    full = copy.deepcopy(validated_config)
    _merge(full, yaml.safe_load((REPO / "config/full.yaml").read_text()))
    assert "taichi" in full["datasets"] and _schema_accepts(full)
    check_config_references(full)


@pytest.mark.parametrize(
    ("change", "key", "schema_catches"),
    [
        (lambda c: c["datasets"].update({"../../../evil": c["datasets"]["punching"]}), "'../../../evil'", True),
        (lambda c: c["datasets"]["walking"].update(eval_trial="35_27"), "datasets.walking.eval_trial", False),
        (lambda c: c["table1_movements"].append("kiking"), "table1_movements[4]", False),
        (lambda c: c["datasets"]["kicking"]["trials"].append("074_07"), "datasets.kicking.trials[4]", True),
        (lambda c: c["datasets"]["kicking"].update(eval_trial="74_03\n"), "datasets.kicking.eval_trial", False),
        (lambda c: c["training"].update(pretrain_lr=float("nan")), "training.pretrain_lr", False),
        (lambda c: c["experiments"]["goal_offsets"].append(float("inf")), "experiments.goal_offsets[5]", False),
        (lambda c: c["imputation"].update(dataset="running"), "imputation.dataset", False),
        (lambda c: c["imputation"].update(test_trials=["49_18"]), "imputation.test_trials[0]", False),
        (lambda c: c["imputation"].update(dataset="punching", test_trials=["143_23"]), "leaving none to train on", False),
        (lambda c: c["experiments"].update(generation_source_trial="35_17"), "experiments.generation_source_trial", False),
        (lambda c: c["imputation"].update(figure_frames=[0, 70]), "imputation.figure_frames[1]", False),
        (lambda c: c["datasets"].pop("walking_jogging"), "no dataset 'walking_jogging'", False),
        (lambda c: c["glitch_study"].update(movements=["kiking"]), "glitch_study.movements[0]", False),
        (lambda c: c["protocol_study"].update(readings=["per_movement"]), "protocol_study.readings ['per_movement'] lacks", False),
    ],
)  # fmt: skip
def test_bad_config_is_named_by_its_key(
    validated_config: dict, change, key: str, schema_catches: bool
) -> None:
    config = copy.deepcopy(validated_config)
    change(config)
    assert _schema_accepts(config) is not schema_catches
    with pytest.raises(ConfigError) as info:
        check_config_references(config)
    assert len(info.value.problems) == 1 and key in info.value.problems[0]


def test_cross_reference_error_stops_the_workflow_before_any_job(
    tmp_path: Path, mirror: Path
) -> None:
    from workflow_support import copy_workflow, run_snakemake

    workdir = copy_workflow(tmp_path / "wf")
    path = workdir / "config" / "config.yaml"
    path.write_text(path.read_text().replace('eval_trial: "74_03"', 'eval_trial: "74_99"'))
    proc = run_snakemake(workdir, "-n", "--cores", "1", mirror=mirror, check=False)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0
    assert "datasets.kicking.eval_trial: '74_99' is not among datasets.kicking.trials" in out
    assert "download_trial" not in out


# ----------------------------------------------------------------------------- 4. CLI inputs


@pytest.fixture(scope="module")
def model_and_data(tmp_path_factory: pytest.TempPathFactory, mirror: Path) -> dict[str, Path]:
    """A tiny real dataset (two walking trials) and an autoencoder trained on it."""
    from aedmp.data.preprocess import SegmentationSettings, build_dataset, save_dataset
    from aedmp.models.model_file import save_model_file
    from aedmp.models.training import train_autoencoder_run
    from aedmp.settings import AutoencoderSettings, PretrainSettings

    folder = tmp_path_factory.mktemp("model")
    asf = mirror / "subjects/35/35.asf"
    dataset = build_dataset(
        "walk2",
        [(t, asf, mirror / f"subjects/35/{t}.amc") for t in ("35_01", "35_02")],
        SegmentationSettings(frames=20, window_frames=60),
        1e-10,
    )
    save_dataset(dataset, folder / "d.npz", folder / "d.json")
    checkpoint, _ = train_autoencoder_run(
        dataset.sequences,
        AutoencoderSettings(hidden=(8, 3), masking_p=0.1),
        PretrainSettings(epochs=2, lr=1e-2, batch=64, device="cpu"),
        seed=0,
    )
    save_model_file(folder / "ae.pt", checkpoint)
    return {"model": folder / "ae.pt", "data": folder / "d.npz", "asf": asf}


def _export(files: dict[str, Path], out: Path, **override: Path) -> list[str]:
    paths = {**files, **override}
    return ["export-amc", "--model", str(paths["model"]), "--data", str(paths["data"])] + [
        "--asf",
        str(paths["asf"]),
        "--trial",
        "35_01",
        "-o",
        str(out),
    ]


class _RemovesAFile:
    """A pickle that would delete a file if it were ever unpickled with full pickle."""

    def __init__(self, victim: Path) -> None:
        self.victim = victim

    def __reduce__(self):
        return (os.remove, (str(self.victim),))


def _bad_checkpoint(kind: str, folder: Path, good: Path) -> tuple[Path, str]:
    import torch

    path = folder / f"{kind}.pt"
    if kind == "garbage":
        path.write_bytes(b"this is not a checkpoint\n")
        return path, "not a PyTorch file"
    if kind == "empty":
        path.write_bytes(b"")
        return path, "not a PyTorch file"
    if kind == "hostile":
        (folder / "victim").write_text("x")
        with open(path, "wb") as handle:
            pickle.dump(_RemovesAFile(folder / "victim"), handle)
        return path, "not a PyTorch file"  # a bare pickle is refused before it is read
    if kind == "tensor":
        torch.save(torch.zeros(3), path)
        return path, "it holds a Tensor, not a dict"
    checkpoint = torch.load(good, weights_only=True)
    if kind == "unknown_kind":
        checkpoint["kind"] = "vae"
        torch.save(checkpoint, path)
        return path, "kind 'vae', expected 'autoencoder' or 'aedmp' or 'vaedmp'"
    if kind == "no_init":
        del checkpoint["init"]
        torch.save(checkpoint, path)
        return path, "no entry 'init'"
    checkpoint["state_dict"] = {k: v[:1] for k, v in checkpoint["state_dict"].items()}
    torch.save(checkpoint, path)
    return path, "its autoencoder model cannot be rebuilt"


@pytest.mark.parametrize(
    "kind", ["garbage", "empty", "hostile", "tensor", "unknown_kind", "no_init", "bad_weights"]
)
def test_bad_checkpoint_is_one_line_exit_2(
    tmp_path: Path, model_and_data: dict, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    path, reason = _bad_checkpoint(kind, tmp_path, model_and_data["model"])
    out = tmp_path / "out.amc"
    assert main(_export(model_and_data, out, model=path)) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"aedmp export-amc: error: {path}: not an aedmp model file (")
    assert reason in error and error.count("\n") == 1
    assert "weights_only" not in error and "Traceback" not in error
    assert not out.exists()
    if kind == "hostile":
        assert (tmp_path / "victim").exists()


def _bad_dataset(kind: str, folder: Path, good: Path) -> tuple[Path, str]:
    path = folder / f"{kind}.npz"
    if kind == "garbage":
        path.write_bytes(b"PK\x03\x04 not really a zip")
        return path, "not a NumPy .npz archive"
    with np.load(good) as archive:
        arrays = {k: archive[k] for k in archive.files}
    if kind == "no_sequences":
        del arrays["sequences"]
        reason = "no array 'sequences'"
    elif kind == "wrong_shape":
        arrays["offset"] = arrays["offset"][:-1]
        reason = "array 'offset' has D ="
    else:  # an array of objects would need pickle
        arrays["channels"] = np.array(list(arrays["channels"]), dtype=object)
        reason = "not a NumPy .npz archive of plain arrays"
    np.savez(path, **arrays)
    return path, reason


@pytest.mark.parametrize("kind", ["garbage", "no_sequences", "wrong_shape", "object_array"])
def test_bad_dataset_is_one_line_exit_2(
    tmp_path: Path, model_and_data: dict, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    path, reason = _bad_dataset(kind, tmp_path, model_and_data["data"])
    out = tmp_path / "out.amc"
    assert main(_export(model_and_data, out, data=path)) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"aedmp export-amc: error: {path}: not an aedmp dataset (")
    assert reason in error and error.count("\n") == 1
    assert not out.exists()


def test_model_of_another_dataset_is_one_line_exit_2(
    tmp_path: Path, model_and_data: dict, capsys: pytest.CaptureFixture[str]
) -> None:
    with np.load(model_and_data["data"]) as archive:
        arrays = {k: archive[k] for k in archive.files}
    keep = slice(0, -1)  # one channel fewer than the model's inputs
    for name in ("sequences", "radians"):
        arrays[name] = arrays[name][..., keep]
    for name in ("channels", "offset", "scale"):
        arrays[name] = arrays[name][keep]
    other = tmp_path / "other.npz"
    np.savez(other, **arrays)
    out = tmp_path / "out.amc"
    assert main(_export(model_and_data, out, data=other)) == 2
    error = capsys.readouterr().err
    assert "it was trained on another dataset" in error and error.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize("role", ["model", "data"])
def test_fifo_as_model_or_dataset_is_refused(
    tmp_path: Path, model_and_data: dict, capsys: pytest.CaptureFixture[str], role: str
) -> None:
    fifo = tmp_path / ("m.pt" if role == "model" else "d.npz")
    os.mkfifo(fifo)
    watchdog = _FifoWatchdog(fifo)
    out = tmp_path / "out.amc"
    assert main(_export(model_and_data, out, **{role: fifo})) == 2
    assert capsys.readouterr().err == (
        f"aedmp export-amc: error: not a regular file but a FIFO: {fifo}\n"
    )
    assert not out.exists()
    watchdog.stop()


def test_good_export_still_works(tmp_path: Path, model_and_data: dict, skeleton35) -> None:
    out = tmp_path / "out.amc"
    assert main(_export(model_and_data, out)) == 0
    assert parse_amc(out, skeleton35).n_frames == 20


# ----------------------------------------------------------------------------- fuzz

#: Bytes that corruptions insert: number and line syntax, whitespace, invalid UTF-8, a BOM.
_NOISE = st.sampled_from(
    [b"\r", b"\n", b"\r\n", b" ", b"\t", b"-", b".", b"e", b"0", b"7", b"x", b"#", b":"]
    + [b"\x00", b"\xff", b"\xef\xbb\xbf", b"(", b")", b"end", b"begin", b"1e999", b"nan"]
)


@st.composite
def corrupted(draw, data: bytes) -> bytes:
    """``data`` with one to three random corruptions (cuts, deletions, insertions,
    replacements, line shuffles, BOM, CR-only or missing final line ends)."""
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(
            st.sampled_from(
                [
                    "truncate",
                    "truncate_at_line",
                    "delete",
                    "insert",
                    "replace",
                    "drop_line",
                    "duplicate_line",
                    "swap_lines",
                    "bom",
                    "cr_only",
                    "no_final_newline",
                ]
            )
        )
        if kind == "truncate":
            data = data[: draw(st.integers(0, max(0, len(data) - 1)))]
        elif kind == "truncate_at_line":
            data = data[: data.rfind(b"\n", 0, draw(st.integers(0, len(data)))) + 1]
        elif kind in ("delete", "insert", "replace"):
            start = draw(st.integers(0, len(data)))
            stop = start + draw(st.integers(0 if kind == "insert" else 1, 40))
            noise = b"" if kind == "delete" else b"".join(draw(st.lists(_NOISE, max_size=4)))
            data = data[:start] + noise + data[stop if kind != "insert" else start :]
        elif kind in ("drop_line", "duplicate_line", "swap_lines"):
            lines = data.split(b"\n")
            i = draw(st.integers(0, len(lines) - 1))
            j = draw(st.integers(0, len(lines) - 1))
            if kind == "drop_line":
                del lines[i]
            elif kind == "duplicate_line":
                lines.insert(j, lines[i])
            else:
                lines[i], lines[j] = lines[j], lines[i]
            data = b"\n".join(lines)
        elif kind == "bom":
            data = b"\xef\xbb\xbf" + data
        elif kind == "cr_only":
            data = data.replace(b"\r\n", b"\r")
        else:
            data = data.rstrip(b"\r\n")
    return data


FUZZ = settings(
    max_examples=700,
    deadline=None,
    database=None,  # nothing written outside tmp_path (no .hypothesis folder)
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@pytest.fixture(scope="module")
def fuzz_amc(mirror: Path) -> bytes:
    return (mirror / f"subjects/35/{FUZZ_TRIAL}.amc").read_bytes()


@FUZZ
@given(data=st.data())
def test_fuzzed_amc_is_a_parse_error_or_the_same_trial(fuzz_amc: bytes, skeleton35, data) -> None:
    broken = data.draw(corrupted(fuzz_amc))
    try:
        motion = parse_amc_text(
            decode_text(broken, "fuzz.amc"), skeleton35, "fuzz.amc", expected_frames=FUZZ_FRAMES
        )
    except ParseError as error:
        assert str(error).startswith("fuzz.amc")
        assert error.line is None or 1 <= error.line <= broken.count(b"\n") + 1
        return
    assert motion.n_frames == FUZZ_FRAMES and broken.endswith(b"\n")


@settings(FUZZ, max_examples=500)
@given(data=st.data())
def test_fuzzed_asf_is_a_parse_error_or_a_whole_skeleton(asf35: Path, skeleton35, data) -> None:
    broken = data.draw(corrupted(asf35.read_bytes()))
    try:
        skeleton = parse_asf_text(decode_text(broken, "fuzz.asf"), "fuzz.asf")
    except ParseError as error:
        assert str(error).startswith("fuzz.asf")
        assert error.line is None or 1 <= error.line <= broken.count(b"\n") + 1
        return
    assert len(skeleton.bones) == len(skeleton35.bones) and broken.endswith(b"\n")
