$schema: "https://json-schema.org/draft/2020-12/schema"
title: aedmp workflow configuration
type: object
additionalProperties: false
required: [data, datasets, table1_movements, preprocess, dmp, pca, autoencoder, training, imputation, experiments]

$defs:
  trial_id:
    description: >-
      CMU trial id SS_TT, no leading zero in the subject. JSON Schema's `$` also matches
      before a final newline in Python; aedmp.config_support.check_config_references
      re-checks every id exactly (and every cross-reference) right after validation.
    type: string
    pattern: "^[1-9][0-9]*_[0-9]{2}$"
  positive_int:
    type: integer
    minimum: 1

properties:
  data:
    type: object
    additionalProperties: false
    properties:
      source: {type: string, minLength: 1, default: "http://mocap.cs.cmu.edu"}
      skip_unavailable: {type: boolean, default: false}
      manifest: {type: string, default: "config/manifest.tsv"}
      retries: {type: integer, minimum: 0, default: 4}
      timeout_s: {type: number, exclusiveMinimum: 0, default: 60}
  datasets:
    type: object
    minProperties: 1
    propertyNames: {pattern: "^[a-z][a-z0-9_]*$"}  # names become file names
    additionalProperties:
      type: object
      additionalProperties: false
      required: [trials, eval_trial]
      properties:
        trials:
          type: array
          minItems: 1
          uniqueItems: true
          items: {$ref: "#/$defs/trial_id"}
        eval_trial: {$ref: "#/$defs/trial_id"}
        preprocess:
          description: per-dataset overrides of the global preprocess settings
          type: object
          additionalProperties: false
          properties:
            segmentation: {enum: [window, resample]}
            window_frames: {type: integer, minimum: 8}
            start_frame: {type: integer, minimum: 0}
            segments_per_trial: {$ref: "#/$defs/positive_int"}
  table1_protocol: {enum: [per_movement, walking_model, one_sequence], default: one_sequence}
  glitch_study:
    type: object
    additionalProperties: false
    default: {}
    properties:
      movements:
        type: array
        uniqueItems: true
        items: {type: string}
        default: [kicking]
      heldout: {type: boolean, default: true}
  protocol_study:
    type: object
    additionalProperties: false
    default: {}
    properties:
      readings:
        type: array
        items: {enum: [per_movement, walking_model, one_sequence]}
        uniqueItems: true
        minItems: 1
        default: [per_movement, walking_model, one_sequence]
      walking_model:
        type: object
        additionalProperties: false
        default: {}
        properties:
          reference: {type: string, default: walking}
      capacity:
        type: object
        additionalProperties: false
        default: {}
        properties:
          dataset: {type: string, default: walking}
          n_train:
            type: array
            minItems: 1
            items:
              anyOf:
                - {$ref: "#/$defs/positive_int"}
                - {const: all}
            default: [1, 2, 4, 8, all]
          latent:
            type: array
            minItems: 1
            items: {$ref: "#/$defs/positive_int"}
            default: [5, 10]
  generalisation:
    type: object
    additionalProperties: false
    default: {}
    properties:
      movements:
        type: array
        items: {type: string}
        uniqueItems: true
        default: [walking, kicking]
      fold_training: {enum: [batched, per_fold], default: batched}
      fold_seeds: {type: integer, minimum: 1, default: 3}
      verdict_alpha: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.05}
      bootstrap_samples: {type: integer, minimum: 100, default: 10000}
      bootstrap_seed: {type: integer, minimum: 0, default: 0}
      fractions:
        type: array
        minItems: 1
        items: {type: number, minimum: 0, maximum: 1}
        default: [0.0, 0.25, 0.5, 0.75, 1.0]
      contact_cm: {type: number, exclusiveMinimum: 0, default: 3.0}
      refine_steps: {type: integer, minimum: 0, default: 300}
      refine_lr: {type: number, exclusiveMinimum: 0, default: 0.05}
      map_steps: {type: integer, minimum: 0, default: 300}
      map_lr: {type: number, exclusiveMinimum: 0, default: 0.05}
      map_strengths:
        type: array
        minItems: 1
        items: {type: number, minimum: 0}
        default: [0.0, 0.01, 0.1, 1.0, 10.0, 100.0]
      map_shrinkages:
        type: array
        minItems: 1
        items: {type: number, minimum: 0, maximum: 1}
        default: [1.0]
  table1_movements:
    type: array
    items: {type: string}
    minItems: 1
  preprocess:
    type: object
    additionalProperties: false
    properties:
      frames: {type: integer, minimum: 8, default: 70}
      segmentation: {enum: [window, resample], default: window}
      window_frames: {type: integer, minimum: 8, default: 210}
      start_frame: {type: integer, minimum: 0, default: 0}
      segments_per_trial: {$ref: "#/$defs/positive_int", default: 1}
      variance_threshold: {type: number, minimum: 0, default: 1.0e-10}
      glitch_threshold_deg_s: {type: number, exclusiveMinimum: 0, default: 6000.0}
      glitch_max_s: {type: number, exclusiveMinimum: 0, default: 0.25}
      glitch_repair: {enum: [none, interpolate], default: none}
  dmp:
    type: object
    additionalProperties: false
    properties:
      n_kernels: {$ref: "#/$defs/positive_int", default: 20}
      alpha_z: {type: number, exclusiveMinimum: 0, default: 25.0}
      forcing: {enum: [paper, standard], default: paper}
      ridge: {type: number, minimum: 0, default: 1.0e-6}
  pca:
    type: object
    additionalProperties: false
    properties:
      n_components: {$ref: "#/$defs/positive_int", default: 5}
  autoencoder:
    type: object
    additionalProperties: false
    properties:
      hidden:
        type: array
        minItems: 1
        items: {$ref: "#/$defs/positive_int"}
        default: [36, 20, 5]
      masking_p: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.2}
  training:
    type: object
    additionalProperties: false
    properties:
      device: {enum: [auto, cpu, cuda], default: auto}
      precision: {enum: [float32, float64], default: float32}
      seeds:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: integer, minimum: 0}
        default: [0, 1, 2]
      optimizer: {enum: [adam, sgd], default: adam}
      pretrain_epochs: {type: integer, minimum: 0, default: 3000}
      pretrain_lr: {type: number, exclusiveMinimum: 0, default: 1.0e-2}
      pretrain_batch: {$ref: "#/$defs/positive_int", default: 4096}
      finetune_epochs: {type: integer, minimum: 0, default: 2000}
      finetune_lr: {type: number, exclusiveMinimum: 0, default: 1.0e-3}
      finetune_masking: {type: boolean, default: true}
      lambda_forcing: {type: number, minimum: 0, default: 1.0e-8}
      eta_sparse: {type: number, minimum: 0, default: 1.0}
  imputation:
    type: object
    additionalProperties: false
    properties:
      steps: {$ref: "#/$defs/positive_int", default: 4}
      init: {enum: [mean], default: mean}
      dataset: {type: string, default: walking, description: dataset whose test_trials are held out (III-D, III-E)}
      test_trials:
        description: trials held out of the training data of III-D and III-E
        type: array
        minItems: 1
        uniqueItems: true
        items: {$ref: "#/$defs/trial_id"}
        default: ["35_13"]
      figure_frames:
        description: test frames whose per-step imputations are stored for Fig 9
        type: array
        items: {type: integer, minimum: 0}
        default: [0, 23, 46, 69]
  experiments:
    type: object
    additionalProperties: false
    properties:
      missing_section_observed: {type: integer, minimum: 4, default: 10}
      missing_section_method: {enum: [nearest_shifted, nearest_absolute, mean], default: nearest_shifted}
      generation_steps: {$ref: "#/$defs/positive_int", default: 5}
      generation_source_trial: {$ref: "#/$defs/trial_id", default: "35_01"}
      active_threshold: {type: number, minimum: 0, default: 0.1}
      stride_band_hz:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
        default: [0.5, 3.0]
      amc_source_rate: {type: boolean, default: true}
      goal_offsets:
        type: array
        items: {type: number}
        minItems: 1
        default: [-0.3, -0.15, 0.0, 0.15, 0.3]
  vaedmp:
    type: object
    additionalProperties: false
    default: {}
    properties:
      beta: {type: number, minimum: 0, default: 1.0e-2}
      lambda_forcing: {type: number, minimum: 0, default: 1.0e-8}
      pretrain_epochs: {type: integer, minimum: 0, default: 1000}
      pretrain_lr: {type: number, exclusiveMinimum: 0, default: 1.0e-2}
      finetune_epochs: {type: integer, minimum: 0, default: 600}
      finetune_lr: {type: number, exclusiveMinimum: 0, default: 1.0e-3}
      n_samples: {type: integer, minimum: 2, default: 8}
      sample_seed: {type: integer, minimum: 0, default: 0}
  vaedmp_calibration:
    type: object
    additionalProperties: false
    default: {}
    properties:
      levels:
        type: array
        minItems: 1
        items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
        default: [0.5, 0.8, 0.9, 0.95]
      n_draws: {type: integer, minimum: 2, default: 50}
      seed: {type: integer, minimum: 0, default: 0}
