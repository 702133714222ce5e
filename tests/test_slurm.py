"""The workflow on a real (single-node) SLURM cluster, through ``profiles/slurm``.

A session fixture starts munged, slurmctld and slurmd on this host (:mod:`slurm_cluster`;
no accounting, like many small clusters). The whole ci-config workflow runs through
``--workflow-profile profiles/slurm`` as it is (runtime and mem_mb from its
default-resources and set-resources; the cluster's default partition), in a copy of the
workflow; its tables and metrics must be byte-identical to the local ci run
(:func:`conftest.ci_local_run`, shared with test_execution.py). A training job killed by
``scancel`` mid-way must be resubmitted, and the rerun's result must equal an
uninterrupted run's. The SLURM and local wall times, with the machine's load average, go to
``timing.json`` in the test's tmp dir, to stdout and, under ``make test-slurm``, to
benchmarks/results/slurm_ratio.json (recorded in docs/benchmarks.md, not asserted: on a shared
2-core machine the ratio moved from 0.66 to 2.01 between two runs of the same code).

Only the polling is tuned for a test cluster on the command line (status checks every
second instead of the profile's cluster-friendly 20 s); everything else is the profile's.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from slurm_cluster import SlurmCluster, missing_programs
from workflow_support import copy_workflow, run_snakemake

pytestmark = [pytest.mark.slurm, pytest.mark.e2e]

#: What a SLURM run runs in its main process: the target rule and workflow/rules/download.smk's
#: local rules.
LOCAL_RULES = {"all", "download_trial", "data_availability"}
JOBS_BEFORE_GROUPING = 103  # SLURM jobs of the ci-config run without job groups (issue 13)
LOCAL_JOB = re.compile(r"^(?:local)?(?:rule|checkpoint) (?!all:)\w+:", re.M)  # a local job

#: Set by `make test-slurm`: the file the SLURM and local wall times are also written to.
RATIO_FILE_ENV = "AEDMP_SLURM_RATIO_FILE"

SUBMITTED = re.compile(
    r"Job (\S+) has been submitted with SLURM jobid (\d+) \(log: (\S+)\)\.", re.M
)


@pytest.fixture(scope="session")
def slurm(tmp_path_factory):
    missing = missing_programs()
    if missing:
        pytest.skip(
            f"SLURM cannot be used here: {', '.join(missing)} not installed "
            "(.ci/run installs Debian's slurm-wlm and munge with apt-get)"
        )
    cluster = SlurmCluster(tmp_path_factory.mktemp("slurm-cluster"))
    try:
        cluster.start()
        yield cluster
    finally:
        cluster.stop()


def slurm_args(logdir: Path) -> tuple[str, ...]:
    return (
        "--workflow-profile",
        "profiles/slurm",
        # The ci config, as the local run's profile (profiles/ci) sets it.
        "--configfile",
        "config/config.yaml",
        "config/ci.yaml",
        # No --default-resources: on the command line it would replace the profile's
        # (runtime, mem_mb); the test cluster's partition is its default one.
        "--slurm-keep-successful-logs",
        "--slurm-logdir",
        str(logdir),
        # A test cluster: poll every second (the profile's 20 s suit a shared cluster).
        "--slurm-init-seconds-before-status-checks",
        "1",
        "--seconds-between-status-checks",
        "1",
    )


def _commit() -> str | None:
    """The repository's commit (with ``+dirty`` for uncommitted changes), None without git."""
    repo = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(repo), *args], capture_output=True, text=True, check=True
        ).stdout.strip()

    try:
        head = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+dirty" if dirty else "")


def slurm_env(slurm: SlurmCluster) -> dict[str, str]:
    return slurm.env(f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")


@pytest.fixture(scope="module")
def slurm_run(tmp_path_factory, mirror, slurm, ci_local_run):
    root = tmp_path_factory.mktemp("slurm-run")
    wd = copy_workflow(root / "wf")
    load_before = os.getloadavg()
    start = time.monotonic()
    proc = run_snakemake(
        wd,
        *slurm_args(root / "slurm-logs"),
        mirror=mirror,
        timeout=2400,
        extra_env=slurm_env(slurm),
    )
    wall = time.monotonic() - start
    submitted = SUBMITTED.findall(proc.stdout + proc.stderr)
    timing = {
        "local_s": round(ci_local_run.wall_s, 1),
        "slurm_s": round(wall, 1),
        "ratio": round(wall / ci_local_run.wall_s, 2),
        "slurm_jobs": len(submitted),
        # every job of the same DAG, as the local run ran them (one SLURM job each ungrouped)
        "jobs_without_groups": len(LOCAL_JOB.findall(ci_local_run.output.read_text())),
        "slurm_jobs_before_grouping_issue13": JOBS_BEFORE_GROUPING,
        # The machine's load average (1, 5, 15 min) when the SLURM run started (the local
        # run had just ended) and when it ended: both runs share the CPUs with whatever else
        # runs, and contention stretches them differently.
        "load_average_before_slurm": [round(x, 2) for x in load_before],
        "load_average_after_slurm": [round(x, 2) for x in os.getloadavg()],
        "cpus": os.cpu_count(),
        "commit": _commit(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    (root / "timing.json").write_text(json.dumps(timing, indent=2) + "\n")
    print(f"\nSLURM vs local ({root / 'timing.json'}): {timing}")
    # `make test-slurm` keeps the last run's timing in the repository
    # (benchmarks/results/slurm_ratio.json, docs/benchmarks.md): the one file a test writes
    # outside its tmp dir, and only where that variable names it.
    if os.environ.get(RATIO_FILE_ENV):
        Path(os.environ[RATIO_FILE_ENV]).write_text(json.dumps(timing, indent=2) + "\n")
    return {"wd": wd, "out": proc.stdout + proc.stderr, "submitted": submitted, "timing": timing}


def rules_in(text: str) -> set[str]:
    return set(re.findall(r"^\s*(?:local)?(?:rule|checkpoint) (\w+):", text, re.M))


def test_every_job_went_through_sbatch(slurm_run, slurm, ci_local_run):
    submitted = slurm_run["submitted"]
    assert submitted, slurm_run["out"][-3000:]
    # Only the target rule `all` (no command) and the local rules (the downloads, which need
    # the network, and the availability checkpoint) run in the main process.
    local = set(re.findall(r"^local(?:rule|checkpoint) (\w+):", slurm_run["out"], re.M))
    assert local == LOCAL_RULES, local
    logs = [Path(log) for _, _, log in submitted]
    for log in logs:
        assert log.is_file() and log.stat().st_size > 0, log
    ran_in_slurm = set().union(*(rules_in(log.read_text()) for log in logs))
    # Every rule the local run ran (each writes its log under logs/) ran inside a SLURM job.
    local_rules = rules_in(ci_local_run.output.read_text()) - LOCAL_RULES
    assert ran_in_slurm == local_rules, local_rules ^ ran_in_slurm
    # And SLURM ran every submitted job to the end with exit status 0. The controller's log
    # says so for every job: squeue forgets a job MinJobAge (300 s) after it ends, so it
    # lists only the last few minutes' jobs; those must be COMPLETED too.
    statuses = slurm.exit_statuses()
    assert {statuses.get(jobid) for _, jobid, _ in submitted} == {0}, statuses
    states = dict(
        line.split("|")
        for line in slurm.run("squeue", "--states=all", "-h", "-o", "%i|%T").stdout.split()
    )
    listed = {states[jobid] for _, jobid, _ in submitted if jobid in states}
    assert listed <= {"COMPLETED"}, states


def test_groups_submit_at_most_a_third_of_the_jobs(slurm_run):
    # Both readings of issue 13's "a third of today's SLURM jobs": of the jobs the same DAG
    # has without groups (it has grown since, by the reading, generalisation and VAE-DMP
    # stages), and of the 103 SLURM jobs of the run the issue measured.
    timing = slurm_run["timing"]
    assert timing["slurm_jobs"] <= timing["jobs_without_groups"] / 3, timing
    assert timing["slurm_jobs"] <= JOBS_BEFORE_GROUPING / 3, timing


def result_files(wd: Path) -> list[Path]:
    tables = [
        wd / "results/tables" / f"table{n}.{ext}" for n in (1, 2) for ext in ("csv", "md", "tex")
    ]
    return tables + sorted((wd / "results/metrics").rglob("*.json"))


def test_tables_and_metrics_are_byte_identical_to_the_local_run(slurm_run, ci_local_run):
    wd, local = slurm_run["wd"], ci_local_run.workdir
    files = result_files(local)
    assert len(files) > 20
    assert [p.relative_to(local) for p in files] == [p.relative_to(wd) for p in result_files(wd)]
    for path in files:
        rel = path.relative_to(local)
        assert (wd / rel).read_bytes() == path.read_bytes(), rel


def test_scancelled_job_is_resubmitted_and_the_rerun_matches(slurm_run, slurm, mirror):
    """Last in this module: it changes the SLURM run's copy (longer pre-training)."""
    wd = slurm_run["wd"]
    target = "results/metrics/noninteg/walking_seed0.json"
    ci = wd / "config" / "ci.yaml"
    cfg = yaml.safe_load(ci.read_text())
    cfg["training"]["pretrain_epochs"] = 3000  # long enough that scancel lands mid-way
    ci.write_text(yaml.safe_dump(cfg))
    # Table I's reading (one_sequence): walking's models are trained on its evaluation trial.
    log = wd / "logs/training/ae_walking__one_sequence.log"
    log.unlink()
    env = {
        **os.environ,
        "AEDMP_DATA_MIRROR": str(mirror),
        "AEDMP_SKIP_UNAVAILABLE": "1",
        "PYTHONPATH": str(wd / "src"),
        **slurm_env(slurm),
    }
    args = (*slurm_args(wd.parent / "slurm-logs-scancel"), target)
    proc = subprocess.Popen(
        [sys.executable, "-m", "snakemake", *args],
        cwd=wd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            if log.exists() and "epoch 1/" in log.read_text():
                break
            time.sleep(0.2)
        assert proc.poll() is None, f"snakemake ended early:\n{proc.stdout.read()[-3000:]}"
        running = slurm.run("squeue", "-h", "-t", "running", "-o", "%i|%k").stdout.split()
        victim = [line.split("|")[0] for line in running if "pretrain_autoencoder" in line]
        assert len(victim) == 1, running
        slurm.run("scancel", victim[0])
        out, _ = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out[-4000:]
    pretrain_jobs = [
        jobid for _, jobid, path in SUBMITTED.findall(out) if "pretrain_autoencoder" in path
    ]
    assert pretrain_jobs[0] == victim[0] and len(pretrain_jobs) == 2, out[-4000:]
    resumed = (wd / target).read_bytes()

    run_snakemake(
        wd,
        *slurm_args(wd.parent / "slurm-logs-uninterrupted"),
        target,
        "--forcerun",
        "pretrain_autoencoder",
        mirror=mirror,
        timeout=600,
        extra_env=slurm_env(slurm),
    )
    assert (wd / target).read_bytes() == resumed
