"""The settings objects: one source of every default (the config schema's)."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest
import yaml

from aedmp import dmp as dmp_core
from aedmp.models.aedmp import AEDMP
from aedmp.models.autoencoder import TiedDenoisingAutoencoder
from aedmp.models.dmp_layer import LatentDMPLayer
from aedmp.settings import (
    DEFAULT_ETA_SPARSE,
    DEFAULT_LAMBDA_FORCING,
    AutoencoderSettings,
    DMPSettings,
    FinetuneSettings,
    PretrainSettings,
    VAEDMPSettings,
)

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = ROOT / "workflow" / "schemas" / "config.schema.yaml"


def schema_defaults(section: str) -> dict:
    properties = yaml.safe_load(SCHEMA.read_text())["properties"][section]["properties"]
    return {key: spec["default"] for key, spec in properties.items() if "default" in spec}


def signature_default(callable_, name):
    return inspect.signature(callable_).parameters[name].default


def test_dmp_settings_defaults_are_the_schemas():
    assert DMPSettings().as_dict() == schema_defaults("dmp")


def test_autoencoder_settings_defaults_are_the_schemas():
    assert AutoencoderSettings().as_dict() == schema_defaults("autoencoder")


def test_training_settings_defaults_are_the_schemas():
    training = schema_defaults("training")
    for cls in (PretrainSettings, FinetuneSettings):
        expected = {name: training[key] for name, key in cls.config_keys().items()}
        assert cls().as_dict() == expected, cls.__name__
    assert DEFAULT_LAMBDA_FORCING == training["lambda_forcing"]
    assert DEFAULT_ETA_SPARSE == training["eta_sparse"]


def test_vaedmp_settings_defaults_are_the_schemas():
    assert VAEDMPSettings().as_dict() == schema_defaults("vaedmp")
    with pytest.raises(ValueError, match="unknown VAEDMPSettings field.*'gamma'"):
        VAEDMPSettings.from_mapping({"gamma": 1.0})


def test_model_constructors_default_to_the_settings():
    ae, dmp = AutoencoderSettings(), DMPSettings()
    assert signature_default(TiedDenoisingAutoencoder, "masking_p") == ae.masking_p
    assert tuple(signature_default(TiedDenoisingAutoencoder, "hidden")) == ae.hidden
    assert signature_default(AEDMP, "lambda_forcing") == DEFAULT_LAMBDA_FORCING
    for name in ("n_kernels", "alpha_z", "forcing", "ridge"):
        assert signature_default(dmp_core.DMP, name) == getattr(dmp, name), name
    layer = LatentDMPLayer(70)
    assert (layer.n_kernels, layer.alpha_z, layer.forcing_form, layer.ridge) == (
        dmp.n_kernels,
        dmp.alpha_z,
        dmp.forcing,
        dmp.ridge,
    )


def test_settings_round_trip_through_plain_dicts():
    dmp = DMPSettings(n_kernels=12, alpha_z=30.0, forcing="standard", ridge=0.0)
    assert DMPSettings.from_mapping(dmp.as_dict()) == dmp
    ae = AutoencoderSettings(hidden=[36, 20, 10], masking_p=0.1)
    assert AutoencoderSettings.from_mapping(ae.as_dict()) == ae
    assert ae.hidden == (36, 20, 10)


def test_training_settings_read_their_stage_keys_only():
    training = {
        "optimizer": "sgd",
        "device": "cpu",
        "precision": "float64",
        "pretrain_epochs": 7,
        "pretrain_lr": 0.5,
        "pretrain_batch": 9,
        "finetune_epochs": 3,
        "finetune_lr": 0.25,
        "finetune_masking": False,
        "seeds": [0],
    }
    assert PretrainSettings.from_training_config(training) == PretrainSettings(
        epochs=7, lr=0.5, batch=9, optimizer="sgd", device="cpu", precision="float64"
    )
    assert FinetuneSettings.from_training_config(training) == FinetuneSettings(
        epochs=3, lr=0.25, optimizer="sgd", device="cpu", precision="float64", masking=False
    )
    with pytest.raises(ValueError, match="finetune_masking must be true or false"):
        FinetuneSettings.from_training_config({**training, "finetune_masking": "yes"})
    del training["finetune_lr"]
    with pytest.raises(ValueError, match="finetune_lr"):
        FinetuneSettings.from_training_config(training)


def test_bad_dmp_settings_are_named():
    with pytest.raises(ValueError, match="unknown DMPSettings field.*'kernels'"):
        DMPSettings.from_mapping({"kernels": 20})
    with pytest.raises(ValueError, match="dmp.forcing"):
        DMPSettings(forcing="sideways")
    with pytest.raises(ValueError, match="n_kernels"):
        DMPSettings(n_kernels=1)


def test_every_default_has_one_source_the_api_schema_and_config_agree():
    """The API's defaults are the settings objects', which are the schema's, which are what
    config/config.yaml sets at top level."""
    from aedmp import api
    from aedmp.data.preprocess import SegmentationSettings
    from aedmp.settings import (
        DEFAULT_GAP_FILL_METHOD,
        DEFAULT_IMPUTATION_STEPS,
        DEFAULT_OBSERVED_FRAMES,
        PreprocessSettings,
    )

    preprocess = PreprocessSettings()
    assert preprocess.as_dict() == schema_defaults("preprocess")
    segmentation = SegmentationSettings()
    for name in ("frames", "segmentation", "window_frames", "start_frame", "segments_per_trial"):
        assert getattr(segmentation, name) == getattr(preprocess, name), name
    for name in ("frames", "window_frames", "variance_threshold"):
        assert signature_default(api.AEDMPModel, name) == getattr(preprocess, name), name
    assert signature_default(api.AEDMPModel, "latent") == AutoencoderSettings().hidden[-1]
    assert signature_default(api.AEDMPModel, "pretrain_epochs") == PretrainSettings().epochs
    assert signature_default(api.AEDMPModel, "finetune_epochs") == FinetuneSettings().epochs
    assert signature_default(api.AEDMPModel.impute, "steps") == DEFAULT_IMPUTATION_STEPS
    assert schema_defaults("imputation")["steps"] == DEFAULT_IMPUTATION_STEPS
    experiments = schema_defaults("experiments")
    assert experiments["missing_section_observed"] == DEFAULT_OBSERVED_FRAMES
    assert experiments["missing_section_method"] == DEFAULT_GAP_FILL_METHOD

    config = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())
    sections = {
        "preprocess": preprocess.as_dict(),
        "dmp": DMPSettings().as_dict(),
        "autoencoder": AutoencoderSettings().as_dict(),
        "imputation": schema_defaults("imputation"),
        "experiments": experiments,
        "training": schema_defaults("training"),
        "vaedmp": VAEDMPSettings().as_dict(),
    }
    for section, defaults in sections.items():
        for key, value in config.get(section, {}).items():
            if key in defaults:
                assert value == defaults[key], f"config.yaml {section}.{key}"
