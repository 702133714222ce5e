"""Execution you can trust (issue: one command, partial reruns, determinism, interrupted runs).

Two full runs of the whole DAG with the ``ci`` profile (tiny training, real data from the
mirror) in two copies of the workflow: their metrics must be identical; changing one config
value must schedule exactly the jobs that depend on it; a training job killed mid-way must
leave nothing that Snakemake would take as complete.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from workflow_support import copy_workflow, run_snakemake

pytestmark = pytest.mark.e2e

CI = ("--workflow-profile", "profiles/ci")


def scheduled_jobs(proc: subprocess.CompletedProcess) -> dict[str, int]:
    """Parse the 'Job stats' table of a dry run into {rule: count}."""
    out = proc.stdout + proc.stderr
    if "Nothing to be done" in out:
        return {}
    match = re.search(r"Job stats:\njob\s+count\n-+\s+-+\n(.*?)\ntotal", out, re.S)
    assert match, out[-3000:]
    jobs = {}
    for line in match.group(1).splitlines():
        rule, count = line.split()
        jobs[rule] = int(count)
    return jobs


def set_config(wd: Path, section: str, key: str, value) -> None:
    path = wd / "config" / "config.yaml"
    cfg = yaml.safe_load(path.read_text())
    cfg[section][key] = value
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))


def test_whole_dag_completes_and_reruns_nothing(ci_runs, mirror):
    wd = ci_runs[0]
    assert (wd / "results/tables/table1.csv").exists()
    assert scheduled_jobs(run_snakemake(wd, *CI, "-n", mirror=mirror)) == {}


def test_same_seed_gives_identical_metrics_across_runs(ci_runs, ci_table1_rerun):
    a, b = ci_runs[0], ci_table1_rerun
    files = sorted(p.relative_to(b) for p in (b / "results/metrics").rglob("*.json"))
    assert len(files) > 10
    for rel in files:
        assert json.loads((a / rel).read_text()) == json.loads((b / rel).read_text()), rel
    assert (a / "results/tables/table1.csv").read_text() == (
        b / "results/tables/table1.csv"
    ).read_text()


def test_changing_pca_components_reruns_only_pca_dmp_and_consumers(ci_runs, mirror, tmp_path):
    wd = ci_runs[1]
    set_config(wd, "pca", "n_components", 4)
    try:
        jobs = scheduled_jobs(run_snakemake(wd, *CI, "-n", mirror=mirror))
    finally:
        set_config(wd, "pca", "n_components", 5)
    assert jobs.get("baseline_pca_dmp", 0) >= 1
    upstream = {
        "download_trial",
        "data_availability",
        "preprocess_dataset",
        "pretrain_autoencoder",
        "train_aedmp",
        "train_aedmp_with_ablation",
        "evaluate_learned_model",
        "baseline_dmp",
        "calibrate_segmentation",
    }
    assert not upstream & set(jobs), jobs


def test_changing_hidden_size_reruns_downstream_of_pretraining_only(ci_runs, mirror):
    wd = ci_runs[1]
    set_config(wd, "autoencoder", "hidden", [36, 20, 4])
    try:
        jobs = scheduled_jobs(run_snakemake(wd, *CI, "-n", mirror=mirror))
    finally:
        set_config(wd, "autoencoder", "hidden", [36, 20, 5])
    aedmp_jobs = jobs.get("train_aedmp", 0) + jobs.get("train_aedmp_with_ablation", 0)
    assert jobs.get("pretrain_autoencoder", 0) >= 4 and aedmp_jobs >= 4, jobs
    assert jobs.get("evaluate_learned_model", 0) >= 4 and "table1" in jobs
    assert not {
        "download_trial",
        "data_availability",
        "preprocess_dataset",
        "baseline_dmp",
        "baseline_pca_dmp",
    } & set(jobs)


def test_changing_a_source_module_reruns_the_rules_that_use_it(ci_runs, mirror):
    wd = ci_runs[1]
    # The copy runs its own src/ (workflow_support): edit it, not the repository's. Snakemake
    # compares content checksums, so the edit must change the file's bytes.
    module = wd / "src" / "aedmp" / "models" / "pca.py"
    original = module.read_text()
    try:
        module.write_text(original + "\n# an edit\n")
        jobs = scheduled_jobs(run_snakemake(wd, *CI, "-n", mirror=mirror))
    finally:
        module.write_text(original)
    assert jobs.get("baseline_pca_dmp", 0) >= 1
    # Code inputs are per step module (aedmp.config_support.step_sources): baseline_dmp shares
    # steps/baselines.py with PCA-DMP, so it reruns too; the stages that import no PCA do not.
    assert not {"download_trial", "preprocess_dataset", "pretrain_autoencoder"} & set(jobs)


def _snakemake_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "snakemake", *args]


def test_killed_training_job_leaves_nothing_and_rerun_matches(tmp_path, mirror):
    wd = copy_workflow(tmp_path / "wf")
    target = "results/metrics/noninteg/walking_seed0.json"
    # Table I's reading (one_sequence): walking's models are trained on its evaluation trial.
    checkpoint = wd / "results/models/walking__one_sequence/ae_seed0.pt"
    run_snakemake(wd, *CI, "results/data/walking.npz", mirror=mirror)
    # Long enough pre-training that the kill lands mid-way.
    set_config(wd, "training", "pretrain_epochs", 4000)
    env = dict(
        os.environ,
        AEDMP_DATA_MIRROR=str(mirror),
        AEDMP_SKIP_UNAVAILABLE="1",
        PYTHONPATH=str(wd / "src"),
        PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
    )
    # --configfile replaces the profile's [config.yaml, ci.yaml], so the 4000 epochs hold.
    only_main_config = ("--workflow-profile", "profiles/ci", "--configfile", "config/config.yaml")
    proc = subprocess.Popen(
        _snakemake_cmd(target, *only_main_config),
        cwd=wd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    log = wd / "logs/training/ae_walking__one_sequence.log"
    deadline = time.time() + 300
    while (
        time.time() < deadline
        and proc.poll() is None
        and not (log.exists() and "epoch 1/" in log.read_text())
    ):
        time.sleep(0.2)
    assert proc.poll() is None, f"snakemake exited early ({proc.returncode})"
    assert log.exists(), "training job never started"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    assert not checkpoint.exists(), "a killed job left its checkpoint behind"
    leftovers = (
        [p.name for p in checkpoint.parent.glob(".*tmp")] if checkpoint.parent.exists() else []
    )
    assert not leftovers, leftovers

    # A SIGKILLed Snakemake cannot release its lock: --unlock is the documented way on.
    run_snakemake(wd, "--unlock", *only_main_config, mirror=mirror)
    run_snakemake(wd, target, *only_main_config, mirror=mirror)
    resumed = json.loads((wd / target).read_text())
    run_snakemake(
        wd, target, "--forcerun", "pretrain_autoencoder", *only_main_config, mirror=mirror
    )
    uninterrupted = json.loads((wd / target).read_text())
    assert resumed == uninterrupted


CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def test_html_report_renders_in_headless_chromium(ci_runs, mirror, tmp_path):
    import shutil

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip(
            "Debian's chromium is not installed (.ci/run installs it); cannot render the report"
        )
    wd = ci_runs[0]
    run_snakemake(wd, *CI, "--report", "results/report.html", mirror=mirror, timeout=600)
    report = wd / "results/report.html"
    assert report.stat().st_size > 10_000
    proc = subprocess.run(
        [
            chromium,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={tmp_path / 'profile'}",
            "--virtual-time-budget=15000",
            "--dump-dom",
            report.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    dom = proc.stdout
    assert proc.returncode == 0, proc.stderr[-2000:]
    # The rendered page lists the figures (their file names appear in the result list).
    for fig in ("fig3.png", "fig6.png", "fig11.png", "table1"):
        assert fig in dom, f"{fig} not in the rendered report"


def test_changing_one_readings_setting_reruns_only_that_reading(ci_runs, mirror):
    wd = ci_runs[1]
    path = wd / "config" / "config.yaml"
    original = path.read_text()
    cfg = yaml.safe_load(original)
    cfg["protocol_study"]["walking_model"]["reference"] = "jogging"
    try:
        path.write_text(yaml.safe_dump(cfg, sort_keys=False))
        out = run_snakemake(wd, *CI, "-n", mirror=mirror)
    finally:
        path.write_text(original)
    jobs = scheduled_jobs(out)
    # the walking_model reading of each of the 4 movements, and the jogging models it needs
    assert jobs.get("evaluate_reading") == 4, jobs
    # (AE-DMP and its lambda = 0 ablation: one batched job)
    assert jobs.get("pretrain_autoencoder") == 1 and jobs.get("train_aedmp_with_ablation") == 1
    assert "train_aedmp" not in jobs, jobs
    assert {"table1_protocols", "fig_protocols", "report_markdown"} <= set(jobs)
    rerun = re.findall(r"output: results/protocols/(\w+)/\w+\.json", out.stdout + out.stderr)
    assert sorted(rerun) == ["walking_model"] * 4, rerun
    assert not {"table1", "evaluate_learned_model", "baseline_dmp", "capacity"} & set(jobs)
