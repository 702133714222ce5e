"""The paper's reported numbers (radians; MSE and SD of the squared joint-angle error),
transcribed from Tables I and II and Sections III-B and III-E, for side-by-side tables."""

from __future__ import annotations

#: Table I's rows (models), in the order of each movement's cells below.
TABLE1_MODELS = ("aedmp", "noninteg", "dmp", "pca_dmp")
# Table I: movement -> model -> (mse, sd), a line per column of the paper's table.
TABLE1 = {
    movement: dict(zip(TABLE1_MODELS, cells))
    for movement, cells in {
        "walking": ((3.3e-4, 1.2e-3), (5.1e-4, 2.4e-3), (5.6e-4, 2.5e-3), (11e-4, 4.0e-3)),
        "balance": ((2.8e-4, 1.7e-3), (2.9e-4, 1.8e-3), (2.7e-4, 1.8e-3), (6.0e-4, 2.4e-3)),
        "kicking": ((2.3e-4, 1.7e-3), (21e-4, 30e-3), (20e-4, 27e-3), (45e-4, 28e-3)),
        "taichi": ((3.4e-4, 1.7e-3), (25e-4, 12e-3), (26e-4, 13e-3), (38e-4, 14e-3)),
        "punching": ((1.5e-4, 0.93e-3), (2.4e-4, 1.7e-3), (8.4e-4, 4.4e-3), (17e-4, 57e-3)),
    }.items()
}
#: The subject of each Table I column (walking 35, balance 49, kicking 74, tai chi 120,
#: punching 143).
TABLE1_SUBJECT = dict(zip(TABLE1, ("35", "49", "74", "120", "143")))

# Section III-B: AE-DMP on walking, error in joint space.
WALKING_IIIB = (3.8e-4, 1.2e-3)

# Section III-E: missing section (first 10 frames observed, last 60 filled).
MISSING_SECTION = (8.1e-4, 3.4e-3)

# Table II: joint -> (mse, sd).
TABLE2 = {
    "right_leg": {
        "hip pitch": (1.5e-3, 2.0e-3),
        "hip yaw": (1.1e-3, 1.3e-3),
        "hip roll": (0.33e-3, 0.50e-3),
        "knee pitch": (5.0e-3, 8.5e-3),
    },
    "left_arm": {
        "shoulder pitch": (0.74e-3, 0.91e-3),
        "shoulder yaw": (0.73e-3, 0.97e-3),
        "shoulder roll": (0.38e-3, 0.048e-3),
        "elbow pitch": (2.7e-3, 3.6e-3),
    },
}

MODEL_LABELS = {
    "aedmp": "AE-DMP",
    "noninteg": "non-integrated",
    "dmp": "DMP",
    "pca_dmp": "PCA-DMP",
    "aedmp_nolambda": "AE-DMP (λ = 0)",
    "vaedmp": "VAE-DMP",
}
MOVEMENT_LABELS = {
    "walking": "walking",
    "balance": "balance",
    "kicking": "kicking",
    "taichi": "tai chi",
    "punching": "punching",
    "jogging": "jogging",
}
