#!/usr/bin/env bash
# Mutation score of the science code against the FAST tests (never the e2e runs).
#
#   benchmarks/mutation.sh [SAMPLE] [SEED]       e.g. benchmarks/mutation.sh report=40,experiments=12,models=8
#
# For each target (a module path under src/aedmp and the fast test files that cover it),
# cosmic-ray (test-only dependency, pinned in environment.txt) lists every mutant; SAMPLE
# says how many of them per target are run (default "all"; "N" for every target, or
# "name=N,..."), drawn with random.Random(SEED) (SEED default 17); the others are marked
# skipped. Each mutant runs its target's tests
# with `pytest -x -m "not e2e"` in a copy of the tree under /tmp (the working tree is never
# mutated), niced. A mutant is killed when the tests fail or time out. The score, the
# sample (job ids and mutations) and every survivor are written to
# benchmarks/results/mutation.json.
set -euo pipefail
REPO="$(cd "$(dirname "$0")/.." && pwd)"
PY="${PYTHON:-$REPO/.venv/bin/python}"
SAMPLE="${1:-all}"
SEED="${2:-17}"
WORK="$(mktemp -d /tmp/aedmp-mutation.XXXXXX)"
trap 'rm -rf "$WORK"' EXIT
# target name | module path (file or folder) | fast tests
TARGETS=(
  "report|src/aedmp/report/verdicts.py|tests/test_report_verdicts.py"
  "experiments|src/aedmp/experiments|tests/test_table1_science.py tests/test_experiments_science.py"
  "models|src/aedmp/models|tests/test_autoencoder.py tests/test_table1_science.py"
)
(cd "$REPO" && git ls-files -z --cached --others --exclude-standard | tar --null -T - -cf - ) \
  | tar -xf - -C "$WORK"
cd "$WORK"
export PYTHONPATH="$WORK/src" OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
export AEDMP_DATA_MIRROR="${AEDMP_DATA_MIRROR:-$(cd "$REPO/../shared/cmu-mocap" && pwd)}"
for target in "${TARGETS[@]}"; do
  IFS='|' read -r name module tests <<<"$target"
  cat >"$name.toml" <<TOML
[cosmic-ray]
module-path = "$module"
timeout = 600.0
excluded-modules = []
test-command = "nice -n 10 $PY -m pytest -x -q -p no:cacheprovider -m 'not e2e' $tests"
[cosmic-ray.distributor]
name = "local"
TOML
  "$PY" -m cosmic_ray.cli init "$name.toml" "$name.sqlite"
  "$PY" - "$name.sqlite" "$SAMPLE" "$SEED" "$name" <<'PYEOF'
import random, sys
from cosmic_ray.work_db import use_db, WorkDB
from cosmic_ray.work_item import WorkResult, WorkerOutcome
path, sample, seed, name = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
if "=" in sample:
    sample = dict(kv.split("=") for kv in sample.split(",")).get(name, "all")
with use_db(path, WorkDB.Mode.open) as db:
    items = sorted(db.pending_work_items, key=lambda w: w.job_id)
    if sample != "all" and int(sample) < len(items):
        keep = {w.job_id for w in random.Random(seed).sample(items, int(sample))}
        for w in items:
            if w.job_id not in keep:
                db.set_result(w.job_id, WorkResult(worker_outcome=WorkerOutcome.SKIPPED))
    print(f"{path}: {len(items)} mutants, running {len(list(db.pending_work_items))}")
PYEOF
  "$PY" -m cosmic_ray.cli exec "$name.toml" "$name.sqlite"
done
"$PY" - "$REPO/benchmarks/results/mutation.json" "$SAMPLE" "$SEED" "${TARGETS[@]}" <<'PYEOF'
import json, sys, datetime
from cosmic_ray.work_db import use_db, WorkDB
from cosmic_ray.work_item import TestOutcome, WorkerOutcome
out, sample, seed, targets = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
report = {"tool": "cosmic-ray 8.7.0", "sample_per_target": sample, "seed": int(seed),
          "date": datetime.date.today().isoformat(), "targets": {}}
killed_all = run_all = 0
for t in targets:
    name, module, tests = t.split("|")
    with use_db(f"{name}.sqlite", WorkDB.Mode.open) as db:
        rows = []
        for item, result in db.completed_work_items:
            if result.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            m = item.mutations[0]
            killed = result.worker_outcome == WorkerOutcome.ABNORMAL or (
                result.test_outcome in (TestOutcome.KILLED, TestOutcome.INCOMPETENT))
            rows.append({"job": item.job_id, "file": str(m.module_path), "line": m.start_pos[0],
                         "operator": m.operator_name, "occurrence": m.occurrence,
                         "killed": bool(killed)})
        total = db.num_work_items
    k = sum(r["killed"] for r in rows)
    killed_all += k; run_all += len(rows)
    report["targets"][name] = {"module": module, "tests": tests.split(), "mutants_total": total,
                               "mutants_run": len(rows), "killed": k,
                               "score": k / len(rows) if rows else None,
                               "survivors": [r for r in rows if not r["killed"]],
                               "sample": [r["job"] for r in rows]}
report["killed"], report["run"] = killed_all, run_all
report["score"] = killed_all / run_all if run_all else None
with open(out, "w") as f:
    json.dump(report, f, indent=1)
print(json.dumps({k: v for k, v in report.items() if k != "targets"}))
for name, t in report["targets"].items():
    print(name, f"{t['killed']}/{t['mutants_run']} of {t['mutants_total']}")
PYEOF
