# The paper's full trial lists: every CMU trial of each movement (subject 35's 23 "walk" and
# 10 "run/jog" trials, and tai chi, 12_04). Loaded on top of config/config.yaml:
#
#   make reproduce CONFIG=config/full.yaml
#
# Not run by the project: 15 of these trials (35_14-16, 35_28-34, 35_19, 35_24-26, 12_04)
# are missing from the reference mirror, so config/manifest.tsv has no hash for them and a
# download of them is validated by parsing (and frame count) only; the hash seen at the
# first download is recorded in results/provenance.json and listed in results/REPORT.md.
# With MIRROR=../shared/cmu-mocap those trials are skipped (and listed as skipped).
datasets:
  walking:
    trials: ["35_01", "35_02", "35_03", "35_04", "35_05", "35_06", "35_07", "35_08", "35_09", "35_10", "35_11",
             "35_12", "35_13", "35_14", "35_15", "35_16", "35_28", "35_29", "35_30", "35_31", "35_32", "35_33", "35_34"]
    eval_trial: "35_01"
  jogging:
    trials: ["35_17", "35_18", "35_19", "35_20", "35_21", "35_22", "35_23", "35_24", "35_25", "35_26"]
    eval_trial: "35_17"
    preprocess:
      window_frames: 160
  walking_jogging:
    trials: ["35_01", "35_02", "35_03", "35_04", "35_05", "35_06", "35_07", "35_08", "35_09", "35_10", "35_11",
             "35_12", "35_13", "35_14", "35_15", "35_16", "35_28", "35_29", "35_30", "35_31", "35_32", "35_33", "35_34",
             "35_17", "35_18", "35_19", "35_20", "35_21", "35_22", "35_23", "35_24", "35_25", "35_26"]
    eval_trial: "35_01"
    preprocess:
      window_frames: 160
  taichi:       # CMU's only tai chi trial (the paper's Table I names subject 120, which has none)
    trials: ["12_04"]
    eval_trial: "12_04"
table1_movements: [walking, balance, kicking, taichi, punching]
