# aedmp workflow configuration. Validated against workflow/schemas/config.schema.yaml
# before any job runs (unknown keys and wrong types stop the run, naming the key).
# Every rule receives the settings it uses through `params:`, so changing one value here
# reruns exactly the jobs that depend on it.

data:
  # Where raw ASF/AMC files come from: CMU's own site (default), a local folder with
  # CMU's layout (subjects/NN/NN.asf, subjects/NN/NN_TT.amc) or a base URL with that layout.
  # The environment variable AEDMP_DATA_MIRROR overrides this value.
  source: "http://mocap.cs.cmu.edu"
  # Trials that the source does not have: false = stop with an error naming the trial;
  # true = warn, skip them, and record them in every table and the report.
  # AEDMP_SKIP_UNAVAILABLE=1 also enables it.
  skip_unavailable: false
  # Manifest of every trial the default config uses (description, frames, canonical hash).
  manifest: "config/manifest.tsv"
  # Download retries (with exponential back-off) and per-request timeout in seconds.
  retries: 4
  timeout_s: 60

# Datasets: name -> trials (CMU ids SS_TT) and the trial evaluated in Table I.
# Exactly the trials whose canonical hash config/manifest.tsv records (every download is
# checked against it), so that a run from CMU's site trains on the same bytes as the runs
# behind the README's numbers. The paper trains on 21 walking and 9 jogging sequences;
# config/full.yaml lists every trial CMU has (23 walks, 10 jogs, tai chi 12_04), some of
# them of unknown hash: `make reproduce CONFIG=config/full.yaml`.
datasets:
  walking:      # subject 35, the "walk" trials of known hash (full: 35_01-16, 35_28-34)
    trials: ["35_01", "35_02", "35_03", "35_04", "35_05", "35_06", "35_07", "35_08", "35_09", "35_10", "35_11",
             "35_12", "35_13"]
    eval_trial: "35_01"
  jogging:      # subject 35, the "run/jog" trials of known hash (full: 35_17-26)
    trials: ["35_17", "35_18", "35_20", "35_21", "35_22", "35_23"]
    eval_trial: "35_17"
    preprocess:
      window_frames: 160   # jog trials are 161-175 frames long: a 210-frame window won't fit
  walking_jogging:  # III-C: one model on walking and jogging together (sparse AE-DMP)
    trials: ["35_01", "35_02", "35_03", "35_04", "35_05", "35_06", "35_07", "35_08", "35_09", "35_10", "35_11",
             "35_12", "35_13", "35_17", "35_18", "35_20", "35_21", "35_22", "35_23"]
    eval_trial: "35_01"
    preprocess:
      window_frames: 160   # the same window for both movements, so their rhythms compare
  balance:      # subject 49, "balance on one leg, outstretched arms"
    trials: ["49_18", "49_19", "49_20"]
    eval_trial: "49_18"
  kicking:      # subject 74, "kick"
    trials: ["74_03", "74_04", "74_05", "74_06"]
    eval_trial: "74_03"
  punching:     # subject 143, "Punching"
    trials: ["143_23"]
    eval_trial: "143_23"
  # Tai chi: the paper's Table I names subject 120, but CMU's index has no tai chi for 120;
  # CMU's only tai chi trial, 12_04, has no known hash, so it is in config/full.yaml only
  # (Table I's tai chi column then says "not in this configuration").

# Movements of Table I, in the paper's column order (each must be a dataset above). A movement
# of the paper's Table I left out here still gets its column, marked "not in this configuration".
table1_movements: [walking, balance, kicking, punching]
# What the Table I models of a movement are trained on (III-B does not say it outright; see
# src/aedmp/experiments/protocols.py and docs/studies.md "Which reading of III-B"):
#   one_sequence  = every model of a movement fitted on its evaluated sequence alone;
#   per_movement  = each movement's own dataset (every trial the data has);
#   walking_model = the walking models serve every movement.
# Chosen by the paper's text, not by the scores: III-B trains the walking model on 21
# sequences and reports its error (3.8e-4) separately; "after that, additional results of
# 5 subjects with 1 sequence for every movement are evaluated" (Table I, whose walking
# AE-DMP, 3.3e-4, is therefore another model). Every reading is computed anyway.
table1_protocol: one_sequence

# The protocol study (workflow/rules/protocols.smk): Table I under every reading of III-B
# (results/tables/table1_protocols.*), with the same hyper-parameters for all, and the
# capacity curve of AE-DMP (results/tables/capacity.csv).
protocol_study:
  readings: [per_movement, walking_model, one_sequence]
  walking_model:
    reference: walking        # the dataset whose models serve every movement
  capacity:
    dataset: walking
    n_train: [1, 2, 4, 8, all]   # the first n trials of the dataset (all = every trial)
    latent: [5, 10]              # size of the autoencoder's last layer

# Table I raw (the data as CMU has it) and with the tracking glitches repaired
# (preprocess.glitch_repair: interpolate), side by side, for these movements
# (workflow/rules/glitches.smk, results/tables/glitch_repair.csv): the movements whose
# trials have glitches (results/data/glitches.csv finds them only in kicking). Same reading
# of III-B (table1_protocol, which must be one of protocol_study.readings), models and
# settings for both; [] turns the study off.
glitch_study:
  movements: [kicking]
  # ... and the held-out (leave-one-trial-out) table of those of them in
  # generalisation.movements, raw and repaired (results/tables/glitch_repair_heldout.csv):
  # the fold models of the generalisation stage trained again on the repaired copy
  # (`kicking__repaired`, every fold and fold seed).
  heldout: true

# Does AE-DMP generalise better than a DMP in joint space? (workflow/rules/generalisation.smk,
# results/tables/heldout.csv, goal_generalisation.csv, missing_section_unseen.csv). Same
# model hyper-parameters as Table I; nothing here was tuned on a held-out trial.
generalisation:
  movements: [walking, kicking]  # leave-one-trial-out over every trial the data has
  # batched = every fold of a movement trained as one batched job (the engine stacks them; fast); per_fold = one job
  # per fold through the training rules (every training seed; for a cluster)
  fold_training: batched
  # Fold models are trained with the first n of training.seeds (fewer when training.seeds
  # has fewer: the ci profile's one), every fold x seed in the same batched job. Each fold's
  # error is the mean over its seeds.
  fold_seeds: 3
  # Every held-out verdict (aedmp.experiments.verdict_statistics.fold_verdict): exact two-sided
  # sign test over folds of the seed-mean error at this level, and a percentile bootstrap
  # interval (this many resamples of the folds, generator seeded) of the geometric-mean
  # error ratio; "holds"/"fails" need both, else "inconclusive".
  verdict_alpha: 0.05
  bootstrap_samples: 10000
  bootstrap_seed: 0
  fractions: [0.0, 0.25, 0.5, 0.75, 1.0]  # goal changes: fraction of the way to the other demonstration's final pose
  contact_cm: 3.0          # a toe within this height of the floor is in contact (foot skating)
  # Gradient-descent fits through a frozen decoder (Adam in whitened coordinates, cosine
  # annealed, best iterate kept): AE-DMP's refinement of a held-out sequence ...
  refine_steps: 300
  refine_lr: 0.05
  # ... and the MAP fill of an unseen trial's missing section: prior strengths beta (plus
  # infinity = the prior mean) and covariance shrinkages (1 = diagonal) chosen by
  # leave-one-out cross-validation on the fold's training trials only.
  map_steps: 300
  map_lr: 0.05
  map_strengths: [0.0, 0.01, 0.1, 1.0, 10.0, 100.0]
  map_shrinkages: [1.0]

preprocess:
  # Frames per sequence after segmentation/scaling (paper: 70).
  frames: 70
  # How a trial becomes 70-frame sequences:
  #   window   = cut `window_frames` consecutive frames (at 120 Hz) starting at
  #              `start_frame`, then resample that window to `frames`;
  #   resample = scale the whole trial to `frames`.
  # The default (a 210-frame = 1.75 s window) was chosen by the calibrate_segmentation rule
  # (plain joint-space DMP only, never the learned models) as the protocol whose DMP row
  # is closest to the paper's; see results/calibration/ and docs/design.md "Segmentation protocol".
  # A dataset may override these keys under datasets.<name>.preprocess.
  segmentation: window
  window_frames: 210
  start_frame: 0
  # Non-overlapping windows taken per trial (1 = one sequence per trial, as the paper).
  segments_per_trial: 1
  # Channels whose variance (rad^2, over the dataset's frames) is below this are dropped
  # (the paper: 6 clavicle/finger channels with variance < 1e-26).
  variance_threshold: 1.0e-10
  # Tracking glitches (aedmp.data.glitches; listed in results/data/glitches.csv, counted in
  # REPORT.md): a joint angle changing faster than this between consecutive 120 Hz frames
  # (6000 deg/s = 50 deg in one frame) is not a movement. Chosen from the angular-speed
  # distribution of every angle channel of every trial of this config (675 786 speeds; the
  # find_glitches rule records it in results/metrics/glitches.json), never from model
  # errors: median 14, 99th percentile 435, 99.9th 1 333, 99.99th 4 267 deg/s; the threshold
  # is 4.5x the 99.9th and 1.4x the 99.99th percentile, above the fastest frame of every
  # walking, jogging, balance and punching trial (5 628 deg/s, a toe), and below the
  # kicking foot's 100-160 deg jumps (12 000-19 500 deg/s).
  glitch_threshold_deg_s: 6000.0
  # Fast transitions of one channel at most this far apart (s) are one glitch (a jump and
  # its return: the kicking foot's last 0.03-0.2 s).
  glitch_max_s: 0.25
  # none = the data as CMU has it (the paper's data, the default); interpolate = each
  # glitch's frames replaced by the straight line between the good frames either side.
  # The glitch_repair study (workflow/rules/glitches.smk) computes Table I both ways.
  glitch_repair: none
  # The root's 6 channels (translation and orientation) are always dropped (paper III-A).

dmp:
  n_kernels: 20            # paper III-B
  alpha_z: 25.0            # beta_z = alpha_z / 4 (critical damping, paper III-B)
  forcing: paper           # paper = eq. 4 as written; standard = s*(g-y0)*sum(psi w)/sum(psi)
  ridge: 1.0e-6            # ridge on the least-squares fit of the forcing weights (eq. 8)

pca:
  n_components: 5          # PCA-DMP baseline (paper III-B)

autoencoder:
  hidden: [36, 20, 5]      # encoder layer sizes; decoder mirrors them with tied weights
  masking_p: 0.2           # probability that an input joint is set to 0 (eq. 2); chosen by benchmarks/search_hyperparameters.py

training:
  device: auto             # auto = CUDA when present, else CPU; or "cpu" / "cuda"
  # Floating-point type of the training arithmetic (models are stored and evaluated in
  # float64 either way); see docs/benchmarks.md "Training speed" for what float32 changes.
  precision: float32
  seeds: [0, 1, 2]         # every model is trained once per seed; tables report the spread
  optimizer: adam
  pretrain_epochs: 3000    # denoising autoencoder pre-training (eq. 2), cosine-annealed lr
  pretrain_lr: 1.0e-2
  pretrain_batch: 4096     # frames per batch (4096 = every frame of a dataset at once)
  finetune_epochs: 2000    # joint AE-DMP training (eq. 9), whole sequences per batch
  finetune_lr: 1.0e-3
  # Eq. 9 with the masking noise of eq. 2 (true: each input joint set to 0 with probability
  # masking_p per frame and epoch, first layer unscaled; evaluated as at test time, scaled
  # by 1 - p) or the autoencoder run as at test time (false). true by the text: the AE-DMP
  # objective is "rewritten from (2) and (8)", (2) being the denoising objective, the model
  # "imbeds DMP into denoising autoencoder", and Fig. 2 draws its input joints "removed by
  # denoising". Both readings are compared in results/tables/joint_objective.csv.
  finetune_masking: true
  lambda_forcing: 1.0e-8   # lambda of eq. 9 (the forcing residual, summed over frames and units, is ~1e8 per demonstration); see docs/benchmarks.md, search
  eta_sparse: 1.0        # eta of eq. 10 (sparse AE-DMP, on the DMP-layer output); the smallest of {0.01, 0.1, 0.3, 1} that gave a jogging-only unit on walking_jogging

imputation:
  steps: 4                 # k of III-D
  init: mean               # initial value of the missing joints: mean (= 0 after normalisation)
  # Test data of III-D and III-E: these trials of `dataset` are held out. The split
  # (results/experiments/heldout/) refits the normalisation on the other trials, and the
  # autoencoder / AE-DMP of both experiments are trained on those only (same settings as
  # every other model), so no test frame is ever trained on.
  dataset: walking
  test_trials: ["35_13"]
  # Test frames (indices into the test sequences' frames) whose per-step imputations are
  # stored for Fig 9.
  figure_frames: [0, 23, 46, 69]

experiments:
  missing_section_observed: 10  # III-E: first 10 frames observed, the last 60 filled
  # III-E: how goal and forcing weights of the unseen part are obtained (all three are
  # computed, this one is reported against the paper): nearest_shifted = the weights of the
  # training demonstration nearest in latent space over the observed window, its goal
  # moved by the start offset; nearest_absolute = its goal unchanged; mean = the mean
  # training weights and goal offset. See aedmp.experiments.missing_section.
  missing_section_method: nearest_shifted
  generation_steps: 5           # interpolation steps between walking and jogging level (III-C), both ends included
  generation_source_trial: "35_01"  # III-C: the walking sequence generated from
  # III-C (Fig 7): a latent unit is "active" for a movement when its mean |y| over that
  # movement's frames exceeds this (tanh units).
  active_threshold: 0.1
  stride_band_hz: [0.5, 3.0]    # III-C: frequency band searched for the stride (hip flexion) frequency
  amc_source_rate: true         # III-C: write generated AMC files resampled to CMU's 120 Hz (real speed)
  goal_offsets: [-0.3, -0.15, 0.0, 0.15, 0.3]   # III-F: latent goal shifts (normalised latent units), a 2-D grid

# VAE-DMP (workflow/rules/vaedmp.smk, aedmp.models.vaedmp): the probabilistic AE-DMP of the
# paper's conclusion, trained for every Table I training set, with samples from its predictive
# (the calibrated III-E band's: config vaedmp_calibration). beta, lambda_forcing and pretrain_lr chosen on walking
# training data by benchmarks/search_vaedmp.py; epochs capped by the stage's cost budget.
vaedmp:
  beta: 1.0e-2             # weight of KL(q(y|x) || N(0, I)), summed over frames and units
  lambda_forcing: 1.0e-8   # lambda of the forcing residual (as eq. 9)
  pretrain_epochs: 1000    # plain-VAE pre-training on every frame (full batch)
  pretrain_lr: 1.0e-2
  finetune_epochs: 600     # joint training, whole sequences per update
  finetune_lr: 1.0e-3
  n_samples: 8             # movements drawn from each model's predictive, per source step
  sample_seed: 0           # seed of those draws (every source step from the same seed)

# The calibrated VAE-DMP fill of an unseen trial's missing section (issue 26;
# workflow/rules/vaedmp.smk: vaedmp_calibration, aedmp.experiments.vaedmp_calibration): the
# generalisation stage's fold models, conformal calibration on each fold's training trials.
vaedmp_calibration:
  levels: [0.5, 0.8, 0.9, 0.95]  # central probabilities of the bands scored (coverage, width)
  n_draws: 50              # Monte-Carlo draws of the predictive per filled sequence
  seed: 0                  # seed of those draws
