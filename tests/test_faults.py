"""The fault matrix (issue 28, docs/faults.md): what the workflow survives, measured.

Every test injects one fault into a run of a sub-DAG of the ``ci`` profile (real data from
the mirror, tiny training) in a copy of the workflow, checks what the user sees and what is
left on disk, then reruns and compares every file under ``results/`` and ``resources/``
(benchmarks excepted: they are timings) with one undisturbed run (:func:`base`) byte for
byte. Marked ``faults``: not part of ``make test``; ``make test-faults`` and ``.ci/run``
run it.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

from test_download import MirrorServer, change_one_value
from test_execution import scheduled_jobs
from workflow_support import copy_workflow, run_snakemake

pytestmark = pytest.mark.faults

CI = ("--workflow-profile", "profiles/ci")
#: Table I's walking models (one_sequence reading): download, preprocess, derive, pretrain
#: the autoencoder, train AE-DMP and its ablation; the sub-DAG every row runs part of.
DATASET = "results/data/walking__one_sequence.npz"
AUTOENCODER = "results/models/walking__one_sequence/ae_seed0.pt"
AEDMP = "results/models/walking__one_sequence/aedmp_seed0.pt"
TRIAL = "35_01"
STATUS = f"resources/cmu/status/{TRIAL}.json"
AMC_PATH = f"/subjects/35/{TRIAL}.amc"
#: A run whose pre-training lasts minutes, so a fault lands while it trains.
LONG_TRAINING = {"training": {"pretrain_epochs": 1_000_000}}


def digests(wd: Path) -> dict[str, str]:
    """SHA-256 of every file under results/ and resources/ (checksum sidecars included),
    benchmarks (wall times) excepted."""
    out = {}
    for top in ("results", "resources"):
        for path in sorted((wd / top).rglob("*")):
            rel = path.relative_to(wd).as_posix()
            if path.is_file() and not rel.startswith("results/benchmarks/"):
                out[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def temporaries(wd: Path) -> list[str]:
    """Temporary files of atomic writes (``.NAME.HOST.PID.RANDOM.tmp``) left anywhere."""
    return sorted(str(p) for top in ("results", "resources") for p in (wd / top).rglob(".*.tmp"))


def overlay(wd: Path, settings: dict) -> tuple[str, ...]:
    """Snakemake arguments running the ci profile with ``settings`` over its config files."""
    path = wd / "config" / "faults_overlay.yaml"
    path.write_text(yaml.safe_dump(settings))
    return (*CI, "--configfile", "config/config.yaml", "config/ci.yaml", str(path))


@pytest.fixture(scope="module")
def base(tmp_path_factory, mirror) -> Path:
    """One undisturbed run to Table I's walking AE-DMP, the reference of every rerun."""
    wd = copy_workflow(tmp_path_factory.mktemp("faults_base") / "wf")
    run_snakemake(wd, AEDMP, *CI, mirror=mirror)
    return wd


@pytest.fixture
def run_copy(base, tmp_path) -> Path:
    """A copy of :func:`base`'s finished run (times and Snakemake's records kept)."""
    wd = tmp_path / "wf"
    shutil.copytree(base, wd, symlinks=True)
    shutil.rmtree(wd / "logs")  # the tests watch the logs of their own run
    return wd


def snakemake_env(wd: Path, mirror) -> dict:
    """The environment :func:`run_snakemake` gives, for runs started with Popen."""
    return dict(
        os.environ,
        AEDMP_DATA_MIRROR=str(mirror),
        AEDMP_SKIP_UNAVAILABLE="1",
        PYTHONPATH=str(wd / "src"),
        PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
    )


_started: list[subprocess.Popen] = []


@pytest.fixture(autouse=True)
def _stop_started_runs():
    """A test that fails half-way leaves no run of its own behind."""
    yield
    while _started:
        proc = _started.pop()
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGCONT)
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=60)


def _terminal_signals() -> None:
    """SIGINT and SIGQUIT as in a terminal: a process started in the background by a
    non-interactive shell (a CI script's `cmd &`, nohup) inherits them ignored, and Python
    then installs no KeyboardInterrupt handler, so Ctrl-C would never reach the run."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGQUIT, signal.SIG_DFL)


def start_snakemake(wd: Path, *args: str, mirror, out: Path) -> subprocess.Popen:
    """Snakemake in its own session (so a signal can reach its whole process group, as
    Ctrl-C or a scheduler does), with the signals of a terminal, its output to ``out``."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "snakemake", *args],
        cwd=wd,
        env=snakemake_env(wd, mirror),
        stdout=out.open("w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
        preexec_fn=_terminal_signals,
    )
    _started.append(proc)
    return proc


def exit_status(proc: subprocess.Popen, out: Path, timeout: float = 300) -> int:
    """The run's exit status once it has stopped; a run still going after ``timeout``
    seconds fails the test with the end of its output."""
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"snakemake still running {timeout} s later:\n{out.read_text()[-3000:]}")


def wait_for(condition, proc: subprocess.Popen, what: str, timeout: float = 240) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, f"snakemake exited ({proc.returncode}) before {what}"
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def training_started(wd: Path):
    log = wd / "logs/training/ae_walking__one_sequence.log"
    return lambda: log.exists() and "epoch 1/" in log.read_text()


def job_process(proc: subprocess.Popen) -> int | None:
    """The pid of the Python of the job Snakemake runs (its rule's step.py script): a
    process of Snakemake's session (it was started as a session leader), read from /proc."""
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == proc.pid:
            continue
        with contextlib.suppress(OSError, IndexError, ValueError):
            stat = Path(f"/proc/{entry}/stat").read_text()
            session = int(stat.rpartition(")")[2].split()[3])  # field 6 of proc(5)
            cmd = Path(f"/proc/{entry}/cmdline").read_bytes().decode().split("\0")
            if (
                session == proc.pid
                and "python" in Path(cmd[0]).name
                and any(c.endswith("step.py") for c in cmd)
            ):
                return int(entry)
    return None


def assert_unlocked(wd: Path) -> None:
    """Snakemake stopped cleanly: it released its lock (no --unlock needed)."""
    locks = wd / ".snakemake/locks"
    assert not locks.exists() or not any(locks.iterdir())


def assert_rerun_identical(wd: Path, base: Path, mirror, *targets: str) -> dict:
    """Rerun the ci profile to ``targets`` (default: the autoencoder); every result must
    equal the undisturbed run's. Returns the jobs the rerun ran, by rule.

    The autoencoder is named as a target: Snakemake does not rebuild a missing intermediate
    whose consumers are complete (as for temp() files), and every file is compared."""
    assert temporaries(wd) == []
    proc = run_snakemake(wd, *dict.fromkeys(targets or (AUTOENCODER,)), *CI, mirror=mirror)
    assert digests(wd) == digests(base)
    assert temporaries(wd) == []
    return scheduled_jobs(proc)


# ------------------------------------------------------------------ 1. a job killed


def test_sigkilled_training_job(run_copy, base, mirror, tmp_path):
    wd, out = run_copy, tmp_path / "killed.out"
    proc = start_snakemake(wd, AEDMP, *overlay(wd, LONG_TRAINING), mirror=mirror, out=out)
    wait_for(training_started(wd), proc, "pre-training started")
    job = job_process(proc)
    assert job is not None
    os.kill(job, signal.SIGKILL)  # as the OOM killer or a scheduler does
    assert exit_status(proc, out) != 0
    text = out.read_text()
    assert "Error in rule pretrain_autoencoder" in text, text[-3000:]
    # Its outputs are gone (Snakemake removes them before a job runs); the AE-DMP is the
    # old run's, older than the autoencoder it will be rebuilt from, so it reruns too.
    assert not (wd / AUTOENCODER).exists() and temporaries(wd) == []
    assert_unlocked(wd)  # Snakemake itself stopped cleanly
    jobs = assert_rerun_identical(wd, base, mirror, AUTOENCODER, AEDMP)
    assert set(jobs) == {"pretrain_autoencoder", "train_aedmp_with_ablation"}, jobs


def test_training_job_over_its_memory_limit(run_copy, base, mirror, tmp_path):
    wd, out = run_copy, tmp_path / "memory.out"
    proc = start_snakemake(
        wd, AUTOENCODER, *CI, "--forcerun", "pretrain_autoencoder", mirror=mirror, out=out
    )
    limited = []

    def job_limited() -> bool:
        # The job's address space capped at 300 MB as soon as its Python starts, before
        # it imports torch (~700 MB): a limit it cannot meet (ulimit -v, prlimit --as).
        job = job_process(proc)
        if job is not None:
            with contextlib.suppress(OSError):
                resource.prlimit(job, resource.RLIMIT_AS, (300 << 20, 300 << 20))
                limited.append(job)
        return bool(limited)

    wait_for(job_limited, proc, "the training job started")
    assert exit_status(proc, out) != 0
    text = out.read_text()
    assert "Error in rule pretrain_autoencoder" in text, text[-3000:]
    lines = [line for line in text.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1 and lines[0].startswith(
        "error: rule pretrain_autoencoder: out of memory ("
    ), text[-3000:]
    assert not (wd / AUTOENCODER).exists() and temporaries(wd) == []
    assert assert_rerun_identical(wd, base, mirror) == {"pretrain_autoencoder": 1}


# ------------------------------------------------------------------ 2. the run interrupted


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_run_interrupted_during_training(signum, run_copy, base, mirror, tmp_path):
    wd, out = run_copy, tmp_path / "interrupted.out"
    proc = start_snakemake(wd, AUTOENCODER, *overlay(wd, LONG_TRAINING), mirror=mirror, out=out)
    wait_for(training_started(wd), proc, "pre-training started")
    os.killpg(proc.pid, signum)
    assert exit_status(proc, out) != 0
    text = out.read_text()
    # Snakemake's own words: Ctrl-C reaches the job as KeyboardInterrupt (logged), a
    # SIGTERM makes the scheduler stop after the (also signalled) running job.
    said = {
        signal.SIGINT: "KeyboardInterrupt",
        signal.SIGTERM: "Will exit after finishing currently running jobs",
    }[signum]
    assert said in text and "Error in rule pretrain_autoencoder" in text, text[-3000:]
    assert not (wd / AUTOENCODER).exists()
    assert_unlocked(wd)  # no --unlock needed
    assert_rerun_identical(wd, base, mirror)


def _stall_amc(path, nth, data):
    return ("stall", data) if path == AMC_PATH else ("ok", data)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_run_interrupted_during_download(signum, base, mirror, tmp_path):
    wd, out = copy_workflow(tmp_path / "wf"), tmp_path / "interrupted.out"
    server = MirrorServer(mirror, _stall_amc)
    try:
        # A long timeout: the download hangs until the interrupt.
        args = overlay(wd, {"data": {"timeout_s": 600, "retries": 0}})
        proc = start_snakemake(wd, STATUS, *args, mirror=server.url, out=out)
        wait_for(lambda: server.count(AMC_PATH) > 0, proc, "the AMC download started")
        os.killpg(proc.pid, signum)
        assert exit_status(proc, out) != 0
    finally:
        server.stop()
    assert not [p for p in (wd / "resources").rglob("*") if p.is_file()]
    assert_unlocked(wd)
    run_snakemake(wd, STATUS, *CI, mirror=mirror)
    expected = {k: v for k, v in digests(base).items() if k.startswith("resources/")}
    assert {k: v for k, v in expected.items() if TRIAL in k or "35.asf" in k} == {
        k: v for k, v in digests(wd).items() if k.startswith("resources/")
    }


@pytest.fixture(scope="module")
def undisturbed_report(base, mirror, tmp_path_factory) -> bytes:
    """``snakemake --report`` of :func:`base`'s autoencoder sub-DAG, written outside it."""
    report = tmp_path_factory.mktemp("report") / "report.html"
    run_snakemake(base, AUTOENCODER, *CI, "--report", str(report), mirror=mirror)
    return report.read_bytes()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_run_interrupted_during_the_report(signum, run_copy, mirror, tmp_path, undisturbed_report):
    wd, out = run_copy, tmp_path / "interrupted.out"
    report = wd / "results/report.html"
    args = (AUTOENCODER, *CI, "--report", str(report))
    interrupted = 0
    for _ in range(4):  # the signal can land after the report is done: then try again
        proc = start_snakemake(wd, *args, mirror=mirror, out=out)
        # While it collects the results (most of its time: rendering and writing take
        # well under a second of its ~15 s, too short to aim at).
        wait_for(lambda: "Building DAG of jobs" in out.read_text(), proc, "the report started")
        os.killpg(proc.pid, signum)
        interrupted += exit_status(proc, out) != 0
        # Never a half-written report: none, or (where the signal came only once the
        # report was written, or Python delivered the KeyboardInterrupt only once the
        # report's thread was done) the complete one.
        if report.exists():
            assert report.read_bytes() == undisturbed_report
            report.unlink()
        if interrupted:
            break
    assert interrupted, out.read_text()[-3000:]
    run_snakemake(wd, *args, mirror=mirror)
    assert report.read_bytes() == undisturbed_report


# ------------------------------------------------------------------ 3. a full disk


@pytest.fixture
def small_results_disk(run_copy):
    """``results/`` of :func:`run_copy` on a 16 MiB tmpfs (its files copied there)."""
    results = run_copy / "results"
    kept = run_copy / "results.kept"
    results.rename(kept)
    results.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root (CI runs as root)")
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(results)],
        capture_output=True,
        text=True,
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        subprocess.run(["cp", "-a", f"{kept}/.", str(results)], check=True)
        shutil.rmtree(kept)
        yield results
    finally:
        subprocess.run(["umount", "-l", str(results)], check=False)


def fill(folder: Path) -> Path:
    """Write a file in ``folder`` until its file system is full; return it."""
    filler = folder / "filler"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT)
    try:
        with contextlib.suppress(OSError):
            while True:
                os.write(fd, b"\0" * 4096)
    finally:
        os.close(fd)
    return filler


def test_full_disk_during_training(small_results_disk, base, mirror):
    wd = small_results_disk.parent
    models = wd / "results/models/walking__one_sequence"
    shutil.rmtree(models)  # the autoencoder's job must write everything anew
    filler = fill(small_results_disk)
    proc = run_snakemake(wd, AUTOENCODER, *CI, mirror=mirror, check=False)
    text = proc.stdout + proc.stderr
    assert proc.returncode != 0
    lines = [line for line in text.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1, text[-3000:]
    assert re.fullmatch(
        r"error: results/models/walking__one_sequence/ae_seed0\.\S+: No space left on device "
        r"\(ENOSPC\); nothing was written under that name: free space and rerun",
        lines[0],
    ), lines[0]
    assert not (wd / AUTOENCODER).exists() and temporaries(wd) == []
    filler.unlink()
    assert_rerun_identical(wd, base, mirror, AUTOENCODER, AEDMP)


# ------------------------------------------------------------------ 4. damaged intermediates


def _flip_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[:-100])


@pytest.mark.parametrize(
    ("damaged", "consumer", "damage"),
    [
        (DATASET, "pretrain_autoencoder", _flip_byte),
        (AUTOENCODER, "train_aedmp_with_ablation", _truncate),
        # another job's valid dataset (all the walking trials, not the one): it loads
        # without complaint, so only the checksum can tell
        (DATASET, "pretrain_autoencoder", "results/data/walking.npz"),
    ],
    ids=["flipped-byte-dataset", "truncated-model", "another-runs-dataset"],
)
def test_damaged_intermediate_fails_its_consumer(damaged, consumer, damage, run_copy, base, mirror):
    wd = run_copy
    path = wd / damaged
    if callable(damage):
        damage(path)
    else:
        shutil.copyfile(wd / damage, path)
    # The damage is newer than the consumer's output: Snakemake reruns the consumer.
    outputs = {"pretrain_autoencoder": AUTOENCODER, "train_aedmp_with_ablation": AEDMP}
    proc = run_snakemake(wd, outputs[consumer], *CI, mirror=mirror, check=False)
    text = proc.stdout + proc.stderr
    assert proc.returncode != 0 and f"Error in rule {consumer}" in text, text[-3000:]
    expected = (wd / f"{Path(damaged).parent}/.{path.name}.sha256").read_text().split()[0]
    found = hashlib.sha256(path.read_bytes()).hexdigest()
    lines = [line for line in text.splitlines() if line.startswith("error: ")]
    assert lines == [
        f"error: {damaged}: checksum mismatch, expected sha256 {expected} (recorded in "
        f".{path.name}.sha256 when it was written), found {found}: the file changed after it "
        "was written; delete it and rerun to rebuild it"
    ], text[-3000:]
    # Nothing computed from it: the consumer's outputs are gone (Snakemake removed them
    # before the job); the AE-DMP, where the autoencoder's job failed, is the old run's.
    assert not (wd / outputs[consumer]).exists()
    path.unlink()  # the repair: its producer reruns
    assert_rerun_identical(wd, base, mirror, AUTOENCODER, outputs[consumer])


@pytest.mark.parametrize("kind", ["metrics", "predictions"])
def test_damaged_metrics_and_predictions_fail_the_job_reading_them(kind, tmp_path, monkeypatch):
    """The check is on every job input, whatever its format: a metrics JSON or a
    predictions npz damaged after its job wrote it stops the next job before its step runs."""
    import numpy as np

    from aedmp import steps
    from aedmp.atomic import recording_checksums, write_json_atomic

    path = tmp_path / ("walking_seed0.json" if kind == "metrics" else "walking_seed0.npz")
    with recording_checksums():
        if kind == "metrics":
            write_json_atomic(path, {"rmse": 0.125, "seed": 0})
        else:
            steps.save_arrays(str(path), {"reconstruction": np.arange(12.0).reshape(3, 4)})
    ran = []
    for variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        monkeypatch.setenv(variable, "1")  # run_rule sets them where unset
    monkeypatch.setattr(steps, "step_function", lambda rule: ran.append)
    smk = SimpleNamespace(
        rule="table1", input=[str(path)], output=[], params={}, wildcards={}, threads=1, log=[]
    )
    steps.run_rule(smk)  # intact: the step runs
    assert len(ran) == 1
    _flip_byte(path)
    with pytest.raises(SystemExit, match=rf"^error: {re.escape(str(path))}: checksum mismatch"):
        steps.run_rule(smk)
    assert len(ran) == 1  # the step never ran on the damaged file


def test_checksum_costs_under_one_percent_of_the_job(base):
    """Hashing a typical intermediate vs the job that reads it (its benchmark's wall time)."""
    from aedmp.atomic import file_checksum

    files = [base / DATASET, base / AUTOENCODER, base / "results/data/walking.npz"]
    start = time.perf_counter()
    for path in files:
        file_checksum(path)
    hashing_s = (time.perf_counter() - start) / len(files)
    bench = base / "results/benchmarks/training/ae_walking__one_sequence.tsv"
    job_s = float(bench.read_text().splitlines()[1].split("\t")[0])
    print(f"sha256 of a typical intermediate: {hashing_s * 1e3:.2f} ms; its job: {job_s:.1f} s")
    # Each job hashes its inputs once and its outputs once: a handful of files.
    assert 10 * hashing_s < 0.01 * job_s


# ------------------------------------------------------------------ 5. two runs at once


def test_second_run_in_the_same_checkout_is_refused(run_copy, base, mirror, tmp_path):
    wd, out = run_copy, tmp_path / "first.out"
    first = start_snakemake(
        wd, AUTOENCODER, *CI, "--forcerun", "pretrain_autoencoder", mirror=mirror, out=out
    )
    locks = wd / ".snakemake/locks"
    wait_for(lambda: locks.exists() and any(locks.iterdir()), first, "the first run's lock")
    os.killpg(first.pid, signal.SIGSTOP)  # the first run holds the lock while the second starts
    try:
        second = run_snakemake(wd, AUTOENCODER, *CI, "--forcerun", "derive_training_set",
                               mirror=mirror, check=False)  # fmt: skip
    finally:
        os.killpg(first.pid, signal.SIGCONT)
    text = second.stdout + second.stderr
    assert second.returncode != 0
    assert "Directory cannot be locked" in text, text[-3000:]
    assert first.wait(timeout=300) == 0, out.read_text()[-3000:]
    assert digests(wd) == digests(base)  # the first run's results: as if alone


# ------------------------------------------------------------------ 6. a failing server


#: Trial → what the server does with its AMC (the subject's ASF is always served).
FAILING_SERVER = {
    "35_01": "stall",  # headers and 1000 bytes, then silence for longer than the timeout
    "35_02": "drop",  # the connection closed half-way through the file
    "35_14": "404",  # not in the mirror
    "35_03": "500-twice",  # HTTP 500 twice, then the file
    "35_04": "wrong-hash",  # a valid AMC with one value changed
}
#: Requests for each trial's AMC: 1 + 2 retries, none after a 404 or a success.
FAILING_SERVER_REQUESTS = {"35_01": 3, "35_02": 3, "35_14": 1, "35_03": 3, "35_04": 3}
FAILING_SERVER_REASON = {
    "35_01": r"timed out",
    "35_02": r"truncated body",
    "35_14": r"HTTP 404",
    "35_04": r"canonical sha256 mismatch: expected [0-9a-f]{64}, got [0-9a-f]{64}",
}


def _failing_server(path, nth, data):
    trial = Path(path).stem
    fault = FAILING_SERVER.get(trial) if path.endswith(".amc") else None
    if fault in ("stall", "drop"):
        return fault, data
    if fault == "500-twice" and nth <= 2:
        return "status:500", b""
    if fault == "wrong-hash":
        return "ok", change_one_value(data)
    return "ok", data


def test_downloads_under_a_failing_server(mirror, tmp_path):
    """One run downloading five trials, each under another fault (``--keep-going``)."""
    wd = copy_workflow(tmp_path / "wf")
    server = MirrorServer(mirror, _failing_server)
    try:
        # 2 retries (back-off 1 s, then 2 s); a read stalled for 0.3 s times out.
        args = overlay(wd, {"data": {"timeout_s": 0.3, "retries": 2}})
        statuses = [f"resources/cmu/status/{trial}.json" for trial in FAILING_SERVER]
        proc = run_snakemake(
            wd, *statuses, *args, "--keep-going", mirror=server.url, check=False,
            extra_env={"AEDMP_SKIP_UNAVAILABLE": "0"},
        )  # fmt: skip
        requests = {t: server.count(f"/subjects/35/{t}.amc") for t in FAILING_SERVER}
    finally:
        server.stop()
    assert requests == FAILING_SERVER_REQUESTS
    text = proc.stdout + proc.stderr
    assert proc.returncode != 0
    errors = {}
    for line in text.splitlines():
        if line.startswith("error: "):
            trial = re.search(r"\b(35_\d\d)\b", line)[1]
            assert trial not in errors, line  # one line per failed trial
            errors[trial] = line
    assert sorted(errors) == sorted(FAILING_SERVER_REASON), text[-3000:]
    for trial, reason in FAILING_SERVER_REASON.items():
        assert f"{server.url}/subjects/35/{trial}.amc" in errors[trial], errors[trial]
        assert re.search(reason, errors[trial]), errors[trial]
    # The one that recovered is the mirror's file; of the others nothing is left.
    amc = "subjects/35/35_03.amc"
    assert (wd / "resources/cmu" / amc).read_bytes() == (mirror / amc).read_bytes()
    files = {p.name for p in (wd / "resources").rglob("*") if p.is_file()}
    assert files == {
        "35_03.amc", "35.asf", "35_03.json",
        ".35_03.amc.sha256", ".35.asf.sha256", ".35_03.json.sha256",
    }, files  # fmt: skip
