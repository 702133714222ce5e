"""`aedmp convert`: AMC -> CSV, in-process and as a real subprocess."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from aedmp.cli import main
from aedmp.data.amc import parse_amc
from aedmp.data.asf import parse_asf

SRC = Path(__file__).resolve().parents[1] / "src"


def _read_csv(path: Path) -> list[list[str]]:
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.reader(handle))


def _trial(mirror: Path) -> tuple[Path, Path]:
    return mirror / "subjects/35/35_01.amc", mirror / "subjects/35/35.asf"


def test_convert_writes_header_and_one_row_per_frame(tmp_path: Path, mirror: Path) -> None:
    amc, asf = _trial(mirror)
    out = tmp_path / "nested" / "35_01.csv"
    assert main(["convert", str(amc), "--asf", str(asf), "-o", str(out)]) == 0
    rows = _read_csv(out)
    motion = parse_amc(amc, parse_asf(asf))
    header, body = rows[0], rows[1:]
    assert len(header) == 62 and tuple(header) == motion.channels
    assert header[:4] == ["root.tx", "root.ty", "root.tz", "root.rx"]
    assert len(body) == 358 and all(len(row) == 62 for row in body)
    first = dict(zip(header, body[0]))
    assert (
        first["root.tx"] == "4.40047" and first["lfemur.rz"] == "-9.04925"
    )  # file units, as written
    assert [float(v) for v in body[-1]] == motion.frames[-1].tolist()
    assert sorted(p.name for p in out.parent.iterdir()) == ["35_01.csv"]  # no temporary left


def test_convert_as_a_subprocess(tmp_path: Path, mirror: Path) -> None:
    amc, asf = _trial(mirror)
    out = tmp_path / "35_01.csv"
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(SRC), os.environ.get("PYTHONPATH")])),
    }
    command = [
        sys.executable,
        "-m",
        "aedmp.cli",
        "convert",
        str(amc),
        "--asf",
        str(asf),
        "-o",
        str(out),
    ]
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=60)
    assert done.returncode == 0, done.stderr
    rows = _read_csv(out)
    assert len(rows) == 359 and len(rows[0]) == 62

    broken = tmp_path / "broken.amc"
    broken.write_text(amc.read_text().replace("lfemur -27.9936", "lfemur -27.99x36", 1))
    bad_out = tmp_path / "bad.csv"
    command = [
        sys.executable,
        "-m",
        "aedmp.cli",
        "convert",
        str(broken),
        "--asf",
        str(asf),
        "-o",
        str(bad_out),
    ]
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=60)
    assert done.returncode == 2
    assert f"{broken}:30: expected a number for 'lfemur'" in done.stderr
    assert not bad_out.exists()


@pytest.mark.parametrize("what", ["corrupt_amc", "corrupt_asf", "missing_amc", "missing_asf"])
def test_bad_input_exits_2_and_leaves_no_output(
    tmp_path: Path, mirror: Path, capsys: pytest.CaptureFixture[str], what: str
) -> None:
    amc, asf = _trial(mirror)
    if what == "corrupt_amc":
        amc_copy = tmp_path / "cut.amc"
        amc_copy.write_bytes(amc.read_bytes()[:5000])  # ends inside a frame
        amc = amc_copy
    elif what == "corrupt_asf":
        asf_copy = tmp_path / "bad.asf"
        asf_copy.write_bytes(asf.read_bytes().replace(b"length 7.41015", b"length seven"))
        asf = asf_copy
    elif what == "missing_amc":
        amc = tmp_path / "absent.amc"
    else:
        asf = tmp_path / "absent.asf"
    out = tmp_path / "out" / "trial.csv"
    assert main(["convert", str(amc), "--asf", str(asf), "-o", str(out)]) == 2
    error = capsys.readouterr().err
    assert error.startswith("aedmp convert: error: ")
    assert (amc.name if what.endswith("amc") else asf.name) in error
    if what == "corrupt_asf":
        assert f"{asf}:29: expected a number for length, got 'seven'" in error
    assert not out.exists()
    assert not out.parent.exists() or not any(out.parent.iterdir())


def test_existing_output_survives_a_failed_conversion(tmp_path: Path, mirror: Path) -> None:
    amc, asf = _trial(mirror)
    out = tmp_path / "trial.csv"
    out.write_text("previous\n")
    assert main(["convert", str(tmp_path / "absent.amc"), "--asf", str(asf), "-o", str(out)]) == 2
    assert out.read_text() == "previous\n"


def test_usage_errors_exit_2() -> None:
    with pytest.raises(SystemExit) as info:
        main(["convert", "trial.amc"])  # --asf and -o are required
    assert info.value.code == 2
    with pytest.raises(SystemExit) as info:
        main([])
    assert info.value.code == 2


def test_version_and_python_m_aedmp() -> None:
    import aedmp

    script = str(Path(sys.executable).parent / "aedmp")
    for command in ([script, "--version"], [sys.executable, "-m", "aedmp", "--version"]):
        proc = subprocess.run(command, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0 and proc.stdout == f"aedmp {aedmp.__version__}\n", command
    proc = subprocess.run(
        [sys.executable, "-m", "aedmp"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2 and "COMMAND" in proc.stderr  # usage, as the script's
