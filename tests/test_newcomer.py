"""The newcomer's path: `make`'s argument checks, the torch index step, one-line data errors.

The whole path (a fresh clone, `make reproduce MIRROR=... PROFILE=ci`, the report and every
figure) is run by .ci/run's newcomer step; these are the parts that can be tested alone.
"""

from __future__ import annotations

import http.server
import os
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from workflow_support import copy_workflow, run_snakemake

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))
import install_torch  # noqa: E402  (tools/ is not a package)

needs_make = pytest.mark.skipif(shutil.which("make") is None, reason="GNU make is not installed")


def make(*args: str) -> subprocess.CompletedProcess:
    """`make -n` in the repository: parses the Makefile and prints recipes, runs none."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MAKE", "MFLAGS"))}
    return subprocess.run(
        ["make", "-C", str(REPO), "--no-print-directory", "-n", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )


# ----------------------------------------------------------------------------- make arguments


@needs_make
@pytest.mark.parametrize(
    ("argument", "message"),
    [
        ("MIRROR=/nonexistent/cmu", "MIRROR=/nonexistent/cmu: no folder /nonexistent/cmu/subjects"),
        ("CONFIG=config/nope.yaml", "CONFIG=config/nope.yaml: no such file"),
        ("PROFILE=nope", "PROFILE=nope: no workflow/profiles/nope/config.yaml"),
    ],
)
def test_bad_make_arguments_stop_with_one_line_and_exit_2(argument: str, message: str) -> None:
    proc = make("reproduce", argument)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert proc.stdout == ""  # nothing planned, nothing installed


@needs_make
def test_make_reproduce_passes_profile_config_and_mirror_to_snakemake(mirror: Path) -> None:
    proc = make("reproduce", f"MIRROR={mirror}", "PROFILE=ci", "CONFIG=config/full.yaml")
    assert proc.returncode == 0, proc.stderr
    runs = [ln for ln in proc.stdout.splitlines() if "/snakemake --cores" in ln]
    assert len(runs) == 2 and runs[1].endswith("--report results/report.html")
    for line in runs:
        assert f"AEDMP_DATA_MIRROR={mirror.resolve()} AEDMP_SKIP_UNAVAILABLE=1" in line
        # the ci profile's own overrides stay when a CONFIG is added
        assert "--workflow-profile profiles/ci --configfile config/ci.yaml config/full.yaml" in line
    plain = make("reproduce")
    assert plain.returncode == 0
    assert "AEDMP_DATA_MIRROR" not in plain.stdout and "--workflow-profile" not in plain.stdout


@needs_make
def test_make_installs_torch_from_the_cpu_index_unless_told_otherwise() -> None:
    stamp = ".venv/bin/.aedmp-installed"
    default = make("-B", stamp).stdout
    assert 'tools/install_torch.py --index "https://download.pytorch.org/whl/cpu"' in default
    # the torch step comes before the project (pip then keeps that torch)
    assert default.index("install_torch.py") < default.index("-e '.[workflow]'")
    assert 'install_torch.py --index ""' in make("-B", stamp, "TORCH_INDEX=").stdout


# ----------------------------------------------------------------------------- torch index


def test_the_pinned_torch_version_is_read_from_the_lock(tmp_path: Path) -> None:
    lock = (REPO / "environment.txt").read_text()
    pinned = re.search(r"^torch==(\S+)$", lock, re.MULTILINE).group(1)
    assert install_torch.pinned_torch_version(REPO / "environment.txt") == pinned
    bad = tmp_path / "constraints.txt"
    bad.write_text("numpy==2.0\n")
    with pytest.raises(ValueError, match=f"{bad}: no 'torch==VERSION' line"):
        install_torch.pinned_torch_version(bad)
    assert install_torch.main(["--constraints", str(bad), "--dry-run"]) == 2


def _closed_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # closed again when the block ends


def test_an_index_that_does_not_answer_is_left_out_at_once(capsys) -> None:
    index = f"http://127.0.0.1:{_closed_port()}/whl/cpu"
    start = time.monotonic()
    code = install_torch.main(["--index", index, "--dry-run", "--timeout", "5"])
    elapsed = time.monotonic() - start
    out, err = capsys.readouterr()
    assert code == 0 and elapsed < 5  # refused at once, not waited for
    assert err.count("\n") == 1 and f"TORCH_INDEX {index} does not answer" in err
    assert out == ""  # nothing installed here: torch comes with the project, as without the step


def test_an_index_that_answers_is_added_to_pips_own(tmp_path: Path, capsys) -> None:
    (tmp_path / "whl" / "cpu" / "torch").mkdir(parents=True)
    (tmp_path / "whl" / "cpu" / "torch" / "index.html").write_text("<html></html>")

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, directory=str(tmp_path), **kwargs)

        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        index = f"http://127.0.0.1:{server.server_address[1]}/whl/cpu"
        assert install_torch.probe_index(index, timeout_s=5) is None
        assert install_torch.main(["--index", index, "--dry-run"]) == 0
        missing = install_torch.probe_index(index + "/nothing", timeout_s=5)
        assert missing is not None and missing.startswith("HTTP 404")
    finally:
        server.shutdown()
        server.server_close()
    out, err = capsys.readouterr()
    assert err == ""
    command = out.split()
    assert command[:7] == [
        sys.executable,
        "-m",
        "pip",
        "install",
        "--no-compile",
        "--no-deps",
        "-c",
    ]
    pinned = install_torch.pinned_torch_version(REPO / "environment.txt")
    assert command[-3:] == ["--extra-index-url", index, f"torch=={pinned}"]
    # an empty index leaves torch to the project's own install, from pip's own index
    assert install_torch.main(["--index", "", "--dry-run"]) == 0
    out, err = capsys.readouterr()
    assert out == "" and "TORCH_INDEX is empty" in err


# ----------------------------------------------------------------------------- data errors


@pytest.mark.e2e
def test_a_download_with_the_wrong_hash_fails_in_one_line_naming_both_hashes(
    tmp_path: Path, mirror: Path
) -> None:
    bad_mirror = tmp_path / "mirror" / "subjects" / "49"
    bad_mirror.mkdir(parents=True)
    shutil.copy(mirror / "subjects/49/49.asf", bad_mirror / "49.asf")
    text = (mirror / "subjects/49/49_18.amc").read_text()
    changed = re.sub(
        r"(?m)^(lfemur )(\S)",
        lambda m: m.group(1) + ("1" if m.group(2) != "1" else "2"),
        text,
        count=1,
    )
    assert changed != text
    (bad_mirror / "49_18.amc").write_text(changed)

    from aedmp.data.manifest import canonical_sha256, load_manifest

    expected = load_manifest(REPO / "config/manifest.tsv")[49, "49_18"].canonical_sha256
    found = canonical_sha256(changed)
    workdir = copy_workflow(tmp_path / "wf")
    proc = run_snakemake(
        workdir,
        "--cores",
        "1",
        "resources/cmu/status/49_18.json",
        mirror=tmp_path / "mirror",
        check=False,
    )
    output = proc.stdout + proc.stderr
    assert proc.returncode != 0
    errors = [ln for ln in output.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 1, output[-3000:]
    assert "trial 49_18: canonical sha256 mismatch" in errors[0]
    assert f"expected {expected}, got {found}" in errors[0]
    assert "Traceback" not in output
    assert not (workdir / "resources/cmu/status/49_18.json").exists()
    assert not (workdir / "resources/cmu/subjects/49/49_18.amc").exists()
