# Stage 9: provenance and the generated reproduction report (results/REPORT.md). The HTML
# report is Snakemake's own: `snakemake --report results/report.html` (make reproduce runs it).

FIGURES = [f"results/figures/fig{n}.png" for n in range(3, 12)]
ANIMATIONS = [
    f"results/figures/{name}.gif"
    for name in ("anim_walk_reconstruction", "anim_slow_jog", "anim_punch_goal_shift")
]
EXPERIMENT_METRICS = {
    name: f"results/metrics/{name}.json"
    for name in (
        "imputation",
        "table2_readings",
        "missing_section",
        "missing_section_in_sample",
        "generation",
        "goal_change",
    )
}


rule provenance:
    group:
        "report"
    input:
        status=sorted(
            {f"{RESOURCES}/status/{t}.json" for d in DATASETS.values() for t in d["trials"]}
        ),
        outputs=[
            *FIGURES,
            *ANIMATIONS,
            *EXPERIMENT_METRICS.values(),
            "results/tables/table1.csv",
            "results/tables/table2.csv",
        ],
        code=step_code("provenance"),
    output:
        report("results/provenance.json", caption="../report/provenance.rst", category="Provenance"),
    params:
        config=config,
        benchmark_dir="results/benchmarks",
    conda:
        CONDA_ENV
    log:
        "logs/report/provenance.log",
    benchmark:
        "results/benchmarks/report/provenance.tsv"
    script:
        "../scripts/step.py"


rule report_markdown:
    group:
        "report"
    input:
        unpack(report_inputs),
        code=step_code("report_markdown"),
    output:
        report("results/REPORT.md", caption="../report/report_md.rst", category="Report"),
    params:
        movements=config["table1_movements"],
    conda:
        CONDA_ENV
    log:
        "logs/report/report_markdown.log",
    benchmark:
        "results/benchmarks/report/report_markdown.tsv"
    script:
        "../scripts/step.py"
