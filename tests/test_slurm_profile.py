"""profiles/slurm's resources against every rule's measured memory (tools/slurm_memory.py).

``workflow/profiles/slurm/measured_memory.tsv`` records each rule's peak resident memory
(Snakemake's benchmark ``max_rss``, the largest over its jobs); the profile must give every
rule at least :data:`slurm_memory.MARGIN` times it, through ``set-resources`` or else
``default-resources``. Reads files only: no workflow run.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))
import slurm_memory  # noqa: E402  (tools/ is not a package)

PROFILE = REPO / "workflow/profiles/slurm/config.yaml"
TABLE = PROFILE.parent / "measured_memory.tsv"


@pytest.fixture(scope="module")
def profile() -> dict:
    return yaml.safe_load(PROFILE.read_text())


def given_mem_mb(profile: dict, rule: str) -> int:
    """The mem_mb a job of ``rule`` asks SLURM for under this profile."""
    own = (profile.get("set-resources") or {}).get(rule, {})
    return own.get("mem_mb", profile["default-resources"]["mem_mb"])


def test_profile_sets_default_runtime_and_memory(profile):
    defaults = profile["default-resources"]
    assert isinstance(defaults["runtime"], int) and defaults["runtime"] > 0, defaults
    assert isinstance(defaults["mem_mb"], int) and defaults["mem_mb"] > 0, defaults


def test_every_rule_is_measured_and_gets_its_peak_memory_with_the_margin(profile):
    table = slurm_memory.read_table(TABLE)
    rules = slurm_memory.job_rules()
    assert len(rules) > 40
    # A new rule needs a benchmark: directive and a measurement (tools/slurm_memory.py).
    assert sorted(table) == rules, set(table) ^ set(rules)
    short = {
        rule: (given_mem_mb(profile, rule), float(table[rule]["max_rss_mb"]))
        for rule in rules
        if given_mem_mb(profile, rule) < slurm_memory.MARGIN * float(table[rule]["max_rss_mb"])
    }
    assert not short, f"mem_mb below {slurm_memory.MARGIN}x the measured max_rss: {short}"
    # The peaks are real measurements: a Python process with numpy (and most with torch).
    peaks = [float(row["max_rss_mb"]) for row in table.values()]
    assert max(peaks) > 100 and sum(p > 0 for p in peaks) == len(peaks)


def test_every_rule_gets_several_times_its_measured_wall_time(profile):
    # SLURM kills a job at its time limit; the measured runs are one configuration on one
    # (loaded, 2-core) machine, so each rule gets 3x its longest job at least.
    table = slurm_memory.read_table(TABLE)
    for rule, row in table.items():
        own = (profile.get("set-resources") or {}).get(rule, {})
        minutes = own.get("runtime", profile["default-resources"]["runtime"])
        assert minutes * 60 >= 3 * float(row["max_s"]), (rule, minutes, row["max_s"])


def test_every_benchmark_file_maps_back_to_its_rule():
    patterns = slurm_memory.benchmark_patterns()
    assert sorted(patterns) == slurm_memory.job_rules()  # every rule has a benchmark
    for rule, pattern in patterns.items():
        assert slurm_memory.rule_of(re.sub(r"\{\w+\}", "walking", pattern), patterns) == rule
    # Files that several patterns match go to the most specific one, as the rules'
    # wildcard constraints decide.
    expected = {
        "training/ae_walking__first2.tsv": "pretrain_autoencoder",
        "training/aedmp_walking__first2.tsv": "train_aedmp",
        "training/sparse_walking_jogging.tsv": "train_aedmp",
        "training/vaedmp_walking.tsv": "train_vaedmp",
        "training/aedmp_with_ablation_walking.tsv": "train_aedmp_with_ablation",
        "experiments/heldout_split_walking.tsv": "heldout_split",
        "experiments/heldout_aedmp_walking.tsv": "heldout_aedmp",
        "preprocess/walking__first2.tsv": "derive_training_set",
        "preprocess/walking_jogging.tsv": "preprocess_dataset",
        "protocols/table1_protocols.tsv": "table1_protocols",
    }
    assert {path: slurm_memory.rule_of(path, patterns) for path in expected} == expected
    with pytest.raises(ValueError, match="no rule"):
        slurm_memory.rule_of("nowhere/x.tsv", patterns)


def test_measure_keeps_each_rules_largest_peak_and_wall_time(tmp_path):
    header = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"
    files = {
        "training/ae_walking.tsv": ["16.81\t0:00:16\t253.09", "20.00\t0:00:20\t240.50"],
        "training/ae_kicking.tsv": ["3.00\t0:00:03\t260.00"],
        "training/aedmp_walking.tsv": ["0.40\t0:00:00\tNA"],  # ended before the first sample
    }
    for name, rows in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        rest = "\t1\t1\t1\t0\t0\t0\t0\n"
        (tmp_path / name).write_text(header + "".join(row + rest for row in rows))
    measured = slurm_memory.measure(tmp_path, slurm_memory.benchmark_patterns())
    assert measured == {
        "pretrain_autoencoder": {"jobs": 2, "max_rss_mb": 260.0, "max_s": 20.0},
        "train_aedmp": {"jobs": 1, "max_rss_mb": 0.0, "max_s": 0.4},
    }
    assert slurm_memory.required_mem_mb(541.0) == 900  # 811.5, rounded up to 100 MB


def test_every_job_group_has_its_group_components(profile):
    # A group the profile does not list gets Snakemake's default, one SLURM job per connected
    # part (one per figure, one per evaluation): far more jobs than the profile intends.
    rule_files = sorted((REPO / "workflow/rules").glob("*.smk"))
    groups = {
        name
        for path in rule_files
        for name in re.findall(r"^    group:\n\s+\"(\w+)\"", path.read_text(), re.M)
    }
    assert {"training", "evaluation", "joint_objective", "report"} <= groups, groups
    components = profile["group-components"]
    assert set(components) == groups, set(components) ^ groups
    assert all(isinstance(n, int) and n >= 1 for n in components.values()), components
