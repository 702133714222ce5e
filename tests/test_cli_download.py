"""`aedmp download`: one trial from the local CMU mirror into tmp_path, in-process."""

from __future__ import annotations

import json
import urllib.error
from pathlib import Path

import pytest

from aedmp.cli import main
from aedmp.data import download

UNREACHABLE = "http://127.0.0.1:9"  # never contacted: urlopen is replaced where it is used


@pytest.fixture(autouse=True)
def _no_env_overrides(monkeypatch):
    monkeypatch.delenv("AEDMP_DATA_MIRROR", raising=False)
    monkeypatch.delenv("AEDMP_SKIP_UNAVAILABLE", raising=False)


def files_under(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*") if p.is_file()) if root.exists() else []


def run(tmp_path: Path, repo: Path, trial: str, *options: str) -> int:
    return main(
        [
            "download",
            trial,
            "--status-out",
            str(tmp_path / "status" / f"{trial}.json"),
            "--dest-root",
            str(tmp_path / "cmu"),
            "--manifest",
            str(repo / "config/manifest.tsv"),
            "--no-progress",
            *options,
        ]
    )


def test_download_from_the_local_mirror(tmp_path, repo, mirror, capsys):
    assert run(tmp_path, repo, "35_01", "--source", str(mirror)) == 0
    amc, asf = tmp_path / "cmu/subjects/35/35_01.amc", tmp_path / "cmu/subjects/35/35.asf"
    status_file = tmp_path / "status/35_01.json"
    assert amc.read_bytes() == (mirror / "subjects/35/35_01.amc").read_bytes()
    assert asf.read_bytes() == (mirror / "subjects/35/35.asf").read_bytes()
    status = json.loads(status_file.read_text())
    assert (status["status"], status["frames"], status["amc"]) == ("ok", 358, str(amc))
    assert status["validated_by"] == "canonical_sha256, frames and parse"
    assert files_under(tmp_path) == [asf, amc, status_file]
    assert capsys.readouterr().err == "35_01: ok\n"


def test_defaults_are_relative_to_the_working_directory(tmp_path, repo, mirror, monkeypatch):
    (tmp_path / "config").mkdir()
    (tmp_path / "config/manifest.tsv").write_bytes((repo / "config/manifest.tsv").read_bytes())
    monkeypatch.chdir(tmp_path)
    assert main(["download", "35_01", "--status-out", "s.json", "--source", str(mirror)]) == 0
    status = json.loads((tmp_path / "s.json").read_text())
    assert status["amc"] == "resources/cmu/subjects/35/35_01.amc"
    assert status["validated_by"] == "canonical_sha256, frames and parse"  # manifest was read
    assert (tmp_path / "resources/cmu/subjects/35/35.asf").is_file()


def test_unavailable_trial_exits_2_and_writes_nothing(tmp_path, repo, mirror, capsys):
    assert run(tmp_path, repo, "35_14", "--source", str(mirror)) == 2
    err = capsys.readouterr().err
    looked_at = mirror / "subjects/35/35_14.amc"
    assert err == (
        f"aedmp download: error: {looked_at}: trial 35_14 is unavailable there (no such file)\n"
    )
    assert files_under(tmp_path) == []


def test_skip_unavailable_writes_only_the_status(tmp_path, repo, mirror, capsys):
    with pytest.warns(download.TrialSkippedWarning, match="35_14"):
        assert run(tmp_path, repo, "35_14", "--source", str(mirror), "--skip-unavailable") == 0
    status_file = tmp_path / "status/35_14.json"
    assert json.loads(status_file.read_text())["status"] == "unavailable"
    assert files_under(tmp_path) == [status_file]
    assert capsys.readouterr().err == "35_14: unavailable\n"


def test_source_option_beats_the_environment_which_beats_the_default(
    tmp_path, repo, mirror, monkeypatch
):
    monkeypatch.setenv("AEDMP_DATA_MIRROR", str(tmp_path / "no-such-mirror"))
    assert run(tmp_path / "a", repo, "35_01", "--source", str(mirror)) == 0
    monkeypatch.setenv("AEDMP_DATA_MIRROR", str(mirror))  # instead of CMU's site
    assert run(tmp_path / "b", repo, "35_01") == 0
    status = json.loads((tmp_path / "b/status/35_01.json").read_text())
    assert status["fetched_from"]["amc"] == str(mirror / "subjects/35/35_01.amc")


def test_retries_and_timeout_reach_the_download(tmp_path, repo, monkeypatch, capsys):
    slept: list[float] = []
    timeouts: list[float] = []

    def refuse(request, timeout):
        timeouts.append(timeout)
        raise urllib.error.URLError(ConnectionRefusedError(111, "Connection refused"))

    monkeypatch.setattr(download.time, "sleep", slept.append)
    monkeypatch.setattr(download.urllib.request, "urlopen", refuse)
    options = ("--source", UNREACHABLE, "--retries", "2", "--timeout", "5")
    assert run(tmp_path, repo, "35_01", *options) == 2
    err = capsys.readouterr().err
    assert err == (
        f"aedmp download: error: {UNREACHABLE}/subjects/35/35.asf: network error: "
        "ConnectionRefusedError: [Errno 111] Connection refused (after 3 attempts)\n"
    )
    assert (timeouts, slept) == ([5.0, 5.0, 5.0], [1.0, 2.0])  # default back-off
    assert files_under(tmp_path) == []


@pytest.mark.parametrize(
    "trial, options, message",
    [
        ("35-01", (), "not a CMU trial id: '35-01'"),
        ("35_01", ("--source", "/no/such/mirror"), "/no/such/mirror: data mirror folder does not"),
        ("35_01", ("--source", "ftp://example.org/cmu"), "unsupported data source 'ftp://"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, repo, capsys, trial, options, message):
    assert run(tmp_path, repo, trial, *options) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"aedmp download: error: {message}") and err.count("\n") == 1
    assert files_under(tmp_path) == []
