"""The Snakemake workflow itself: config validation, profiles, and an end-to-end run of the
data stages on the real CMU files (mirror)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import yaml

from workflow_support import copy_workflow, run_snakemake


@pytest.fixture()
def workdir(tmp_path):
    return copy_workflow(tmp_path / "wf")


def test_dry_run_of_whole_workflow_is_clean(workdir, mirror):
    proc = run_snakemake(workdir, "-n", "--cores", "1", mirror=mirror)
    out = proc.stdout + proc.stderr
    assert "download_trial" in out and "data_availability" in out
    assert "Exception" not in out and "Error" not in out


def test_default_profile_is_the_one_used(workdir, mirror):
    proc = run_snakemake(workdir, "-n", mirror=mirror)
    out = proc.stdout + proc.stderr
    assert "Using workflow specific profile profiles/default" in out
    # Its settings are really applied: the profile's default resources show on every job.
    assert "mem_mb=2000" in out
    proc = run_snakemake(workdir, "-n", "--cores", "1", "--workflow-profile", "none", mirror=mirror)
    out = proc.stdout + proc.stderr
    assert "Using workflow specific profile" not in out and "mem_mb=2000" not in out


@pytest.mark.parametrize(
    "section, change, key",
    [
        (None, {"bogus_key": 1}, "bogus_key"),
        ("preprocess", {"frames": "seventy"}, "frames"),
        ("training", {"finetune_lr": -1}, "finetune_lr"),
        ("data", {"skip_unavailable": "maybe"}, "skip_unavailable"),
        ("dmp", {"n_kernel": 20}, "n_kernel"),
    ],
)
def test_bad_config_stops_before_any_job_naming_the_key(workdir, mirror, section, change, key):
    path = workdir / "config" / "config.yaml"
    cfg = yaml.safe_load(path.read_text())
    (cfg if section is None else cfg[section]).update(change)
    path.write_text(yaml.safe_dump(cfg))
    proc = run_snakemake(workdir, "-n", "--cores", "1", mirror=mirror, check=False)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0
    assert "Error validating config" in out and key in out
    assert "download_trial" not in out  # nothing was scheduled


def test_unquoted_trial_ids_are_rejected(workdir, mirror):
    # YAML reads 35_01 as the integer 3501: the schema must catch it.
    cfg = (
        (workdir / "config" / "config.yaml")
        .read_text()
        .replace('eval_trial: "74_03"', "eval_trial: 74_03")
    )
    (workdir / "config" / "config.yaml").write_text(cfg)
    proc = run_snakemake(workdir, "-n", "--cores", "1", mirror=mirror, check=False)
    assert proc.returncode != 0 and "7403" in proc.stdout + proc.stderr


@pytest.mark.e2e
def test_workflow_builds_walking_dataset_from_mirror(workdir, mirror):
    # config/full.yaml: every walking trial CMU has, of which the mirror lacks ten (skipped).
    run_snakemake(
        workdir,
        "--cores",
        "2",
        "results/data/walking.npz",
        "results/data/availability.json",
        "--configfile",  # last: it takes every argument up to the next option
        "config/full.yaml",
        mirror=mirror,
    )
    meta = json.loads((workdir / "results/data/walking.json").read_text())
    with np.load(workdir / "results/data/walking.npz") as z:
        seq, rad = z["sequences"], z["radians"]
    available = sorted(p.stem for p in (mirror / "subjects" / "35").glob("35_*.amc"))
    walk_trials = [t for t in meta["trials_used"]]
    assert set(walk_trials) <= set(available) and len(walk_trials) == 13
    assert seq.shape == (13, 70, 50) and rad.shape == seq.shape
    assert sorted(meta["dropped_low_variance_channels"]) == sorted(
        [
            "rclavicle.ry",
            "rclavicle.rz",
            "lclavicle.ry",
            "lclavicle.rz",
            "rfingers.rx",
            "lfingers.rx",
        ]
    )
    assert all(not c.startswith("root.") for c in meta["channels"])
    # zero mean within [-1, 1] per channel, and the stored map gives radians back
    assert np.allclose(seq.reshape(-1, 50).mean(axis=0), 0, atol=1e-9)
    assert np.abs(seq).max() <= 1 + 1e-12 and np.isclose(np.abs(seq).max(axis=(0, 1)), 1).all()
    offset = np.array([meta["normalisation"]["offset"][c] for c in meta["channels"]])
    scale = np.array([meta["normalisation"]["scale"][c] for c in meta["channels"]])
    assert np.allclose(seq * scale + offset, rad)
    skipped = {s["trial"] for s in meta["trials_skipped"]}
    assert "35_14" in skipped and "35_01" not in skipped
    status = json.loads((workdir / "resources/cmu/status/35_14.json").read_text())
    assert status["status"] == "unavailable"
    assert not (workdir / "resources/cmu/subjects/35/35_14.amc").exists()


def job_resources(out: str) -> list[tuple[str, dict[str, str]]]:
    """``(rule, {resource: value})`` of every job a dry run lists."""
    jobs = re.findall(
        r"^\s*(?:local)?(?:rule|checkpoint) (\w+):\n(?:(?!\s*(?:local)?(?:rule|checkpoint) ).*\n)*?"
        r"\s*resources: (.*)$",
        out,
        re.M,
    )
    return [(rule, dict(item.split("=", 1) for item in line.split(", "))) for rule, line in jobs]


def test_slurm_profile_dry_run_uses_the_slurm_executor_and_resources(workdir, mirror):
    # The profile's default-resources (runtime, mem_mb) reach the jobs; a partition named on
    # the command line replaces that list, so docs/execution.md's command repeats them.
    profile = yaml.safe_load((workdir / "profiles/slurm/config.yaml").read_text())
    defaults, own = profile["default-resources"], profile["set-resources"]
    repeated = [f"{key}={value}" for key, value in defaults.items()]
    for args in (("--default-resources", "slurm_partition=short", *repeated), ()):
        proc = run_snakemake(
            workdir, "--workflow-profile", "profiles/slurm", *args, "-n", mirror=mirror
        )
        out = proc.stdout + proc.stderr
        assert "Using workflow specific profile profiles/slurm" in out
        # Before the availability checkpoint the DAG holds the downloads (local rules, which
        # a dry run does not mark; tests/test_slurm.py checks where they run).
        jobs = job_resources(out)
        assert "download_trial" in {rule for rule, _ in jobs}, out[-2000:]
        for rule, given in jobs:
            wanted = {**defaults, **own.get(rule, {})}
            assert int(given["mem_mb"]) == wanted["mem_mb"], (rule, given)
            assert int(given["runtime"]) == wanted["runtime"], (rule, given)
            assert given.get("slurm_partition") == ("short" if args else None), (rule, given)


def test_walking_model_protocol_evaluates_every_movement_with_the_walking_models(workdir, mirror):
    path = workdir / "config" / "config.yaml"
    cfg = yaml.safe_load(path.read_text())
    cfg["table1_protocol"] = "walking_model"
    cfg["training"]["seeds"] = [0]
    path.write_text(yaml.safe_dump(cfg))
    # Build the data first so that the checkpoint resolves and the evaluation jobs show.
    run_snakemake(workdir, "--cores", "2", "results/data/availability.json", mirror=mirror)
    out = run_snakemake(
        workdir,
        "-n",
        "--cores",
        "1",
        "results/metrics/aedmp/kicking_seed0.json",
        "results/metrics/pca_dmp/kicking.json",
        mirror=mirror,
    ).stdout
    assert "results/models/walking/aedmp_seed0.pt" in out and "results/models/kicking/" not in out
    assert "reference" not in out or "results/data/walking.npz" in out
