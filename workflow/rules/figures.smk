# Stage 8: the paper's figures (Figs 3-11) and three animations, from the outputs of the
# evaluation and experiment stages. One rule per figure; each declares exactly the files
# it reads, takes every setting through params and marks its outputs for the HTML
# report (snakemake --report) with a caption in workflow/report/.
#
# Learned-model figures use the first training seed. Stick figures read the subject's
# ASF through the evaluation trial's download status file (it names the ASF path).

# Figure settings (each reaches its rules through params, so changing one redraws
# exactly the figures that use it).
FIG_SEED = SEEDS[0]  # learned models: the first training seed
FIG_DPI = 200  # PNG resolution
FIG_VIEW = "side"  # stick-figure projection (aedmp.figures.stick.VIEWS)
FIG3_GRID = 5  # Fig 3: n x n grid of decoded latent points
FRAMES = int(config["preprocess"]["frames"])


rule fig3:
    group:
        "figures"
    input:
        data="results/data/walking.npz",
        model=f"results/models/walking/aedmp_seed{FIG_SEED}.pt",
        status=eval_status("walking"),
        code=step_code("fig3"),
    output:
        **figure_outputs("fig3"),
    params:
        seed=FIG_SEED,
        eval_trial=DATASETS["walking"]["eval_trial"],
        grid_size=FIG3_GRID,
        view=FIG_VIEW,
        dpi=FIG_DPI,
    conda:
        CONDA_ENV
    log:
        "logs/figures/fig3.log",
    benchmark:
        "results/benchmarks/figures/fig3.tsv"
    script:
        "../scripts/step.py"


rule fig4:
    group:
        "figures"
    input:
        nolambda=f"results/predictions/aedmp_nolambda/walking_seed{FIG_SEED}.npz",
        aedmp=f"results/predictions/aedmp/walking_seed{FIG_SEED}.npz",
        code=step_code("fig4"),
    output:
        **figure_outputs("fig4"),
    params:
        seed=FIG_SEED,
        dataset="walking",
        dpi=FIG_DPI,
    conda:
        CONDA_ENV
    log:
        "logs/figures/fig4.log",
    benchmark:
        "results/benchmarks/figures/fig4.tsv"
    script:
        "../scripts/step.py"


rule fig5:
    group:
        "figures"
    input:
        aedmp=f"results/predictions/aedmp/kicking_seed{FIG_SEED}.npz",
        noninteg=f"results/predictions/noninteg/kicking_seed{FIG_SEED}.npz",
        code=step_code("fig5"),
    output:
        **figure_outputs("fig5"),
        smoothness="results/metrics/fig5_smoothness.json",
    params:
        seed=FIG_SEED,
        dataset="kicking",
        dt=1.0 / (FRAMES - 1),
        dpi=FIG_DPI,
    conda:
        CONDA_ENV
    log:
        "logs/figures/fig5.log",
    benchmark:
        "results/benchmarks/figures/fig5.tsv"
    script:
        "../scripts/step.py"


FIG6_MODELS = ["aedmp", "noninteg", "dmp", "pca_dmp"]


rule fig6:
    group:
        "figures"
    input:
        metrics=lambda w: [
            f"results/metrics/{m}/{d}.json" for m in FIG6_MODELS for d in fig6_movements()
        ],
        sidecars=lambda w: [f"results/data/{d}.json" for d in fig6_movements()],
        code=step_code("fig6"),
    output:
        **figure_outputs("fig6"),
    params:
        models=FIG6_MODELS,
        movements=lambda w: fig6_movements(),
        dpi=FIG_DPI,
    conda:
        CONDA_ENV
    log:
        "logs/figures/fig6.log",
    benchmark:
        "results/benchmarks/figures/fig6.tsv"
    script:
        "../scripts/step.py"


# Figs 7-11 read the experiment stage's outputs (results/experiments/*.npz).
EXPERIMENTS = config.get("experiments", {})


rule fig7:
    group:
        "figures"
    input:
        generation="results/experiments/generation.npz",
        code=step_code("fig7"),
    output:
        **figure_outputs("fig7"),
    params:
        active_threshold=float(EXPERIMENTS.get("active_threshold", 0.1)),
        dpi=FIG_DPI,
    conda:
        CONDA_ENV
    log:
        "logs/figures/fig7.log",
    benchmark:
        "results/benchmarks/figures/fig7.tsv"
    script:
        "../scripts/step.py"


rule fig8:
    group:
        "figures"
    input:
        generation="results/experiments/generation.npz",
        status=eval_status("walking_jogging"),
        code=step_code("fig8"),
    output:
        **figure_outputs("fig8"),
    params:
        frame_step=6,  # paper: "plotted every 6 steps"
        include_alpha0=False,  # alpha = 0 is the model's own walking reconstruction
        view=FIG_VIEW,
        dpi=FIG_DPI,
    conda:
        CONDA_ENV
    log:
        "logs/figures/fig8.log",
    benchmark:
        "results/benchmarks/figures/fig8.tsv"
    script:
        "../scripts/step.py"


rule fig9:
    group:
        "figures"
    input:
        imputation="results/experiments/imputation_steps.npz",
        status=eval_status("walking"),
        code=step_code("fig9"),
    output:
        **figure_outputs("fig9"),
    params:
        cases=["right_leg", "left_arm"],
        view="oblique",  # turned 30 deg so that the far-side (left) arm is not hidden
        dpi=FIG_DPI,
    conda:
        CONDA_ENV
    log:
        "logs/figures/fig9.log",
    benchmark:
        "results/benchmarks/figures/fig9.tsv"
    script:
        "../scripts/step.py"


rule fig10:
    group:
        "figures"
    input:
        missing_section="results/experiments/missing_section.npz",
        code=step_code("fig10"),
    output:
        **figure_outputs("fig10"),
    params:
        channels=["rfemur.rx", "rtibia.rx"],
        labels=["right hip pitch", "right knee pitch"],
        sequence=0,  # the first test sequence
        dpi=FIG_DPI,
    conda:
        CONDA_ENV
    log:
        "logs/figures/fig10.log",
    benchmark:
        "results/benchmarks/figures/fig10.tsv"
    script:
        "../scripts/step.py"


rule fig11:
    group:
        "figures"
    input:
        goal_change="results/experiments/goal_change.npz",
        code=step_code("fig11"),
    output:
        **figure_outputs("fig11"),
    params:
        goals_shown="cross",  # one unit shifted at a time (+ the original goal); "all" draws the whole grid
        dpi=FIG_DPI,
    conda:
        CONDA_ENV
    log:
        "logs/figures/fig11.log",
    benchmark:
        "results/benchmarks/figures/fig11.tsv"
    script:
        "../scripts/step.py"


# Animations (GIF, matplotlib's PillowWriter), in the report beside the figures.
ANIM_FPS = 15
ANIM_DPI = 100


rule anim_walk_reconstruction:
    group:
        "animations"
    input:
        data="results/data/walking.npz",
        predictions=f"results/predictions/aedmp/walking_seed{FIG_SEED}.npz",
        status=eval_status("walking"),
        code=step_code("anim_walk_reconstruction"),
    output:
        gif=gif_output("anim_walk_reconstruction"),
    params:
        seed=FIG_SEED,
        eval_trial=DATASETS["walking"]["eval_trial"],
        fps=ANIM_FPS,
        dpi=ANIM_DPI,
        view=FIG_VIEW,
    conda:
        CONDA_ENV
    log:
        "logs/figures/anim_walk_reconstruction.log",
    benchmark:
        "results/benchmarks/figures/anim_walk_reconstruction.tsv"
    script:
        "../scripts/step.py"


rule anim_slow_jog:
    group:
        "animations"
    input:
        generation="results/experiments/generation.npz",
        status=eval_status("walking_jogging"),
        code=step_code("anim_slow_jog"),
    output:
        gif=gif_output("anim_slow_jog"),
    params:
        fps=ANIM_FPS,
        dpi=ANIM_DPI,
        view=FIG_VIEW,
    conda:
        CONDA_ENV
    log:
        "logs/figures/anim_slow_jog.log",
    benchmark:
        "results/benchmarks/figures/anim_slow_jog.tsv"
    script:
        "../scripts/step.py"


rule anim_punch_goal_shift:
    group:
        "animations"
    input:
        data="results/data/punching.npz",
        goal_change="results/experiments/goal_change.npz",
        status=eval_status("punching"),
        code=step_code("anim_punch_goal_shift"),
    output:
        gif=gif_output("anim_punch_goal_shift"),
    params:
        fps=ANIM_FPS,
        dpi=ANIM_DPI,
        view="oblique",  # the punch goes forward; turned so that both arms show
    conda:
        CONDA_ENV
    log:
        "logs/figures/anim_punch_goal_shift.log",
    benchmark:
        "results/benchmarks/figures/anim_punch_goal_shift.tsv"
    script:
        "../scripts/step.py"


# Everything this stage draws (for rule all).
FIGURE_TARGETS = [
    f"results/figures/fig{n}.{ext}" for n in range(3, 12) for ext in ("png", "pdf")
] + [
    "results/figures/anim_walk_reconstruction.gif",
    "results/figures/anim_slow_jog.gif",
    "results/figures/anim_punch_goal_shift.gif",
    "results/metrics/fig5_smoothness.json",
]
