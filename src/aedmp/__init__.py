"""aedmp: reproduction of *Efficient movement representation by embedding Dynamic
Movement Primitives in Deep Autoencoders* (Chen, Bayer, Urban, van der Smagt).

Layers, each importing only from the ones before it:
``data`` (CMU ASF/AMC files → normalised 50-channel datasets) → ``dmp`` (the batched,
differentiable DMP core) → ``models`` (autoencoder, AE-DMP, baselines) →
``experiments`` → ``figures`` → ``report``; ``api`` (fit and use a model on your own
recordings) and ``cli`` sit on top.
"""

__version__ = "0.1.0"

#: The Python API (:mod:`aedmp.api`), imported on first use so that ``import aedmp`` stays
#: cheap (the workflow imports it at parse time; the API needs torch).
_API_NAMES = ("AEDMPModel", "load_model", "ModelFileError", "RecordingError")
__all__ = ["__version__", *_API_NAMES]


def __getattr__(name: str):
    if name in _API_NAMES:
        # By name, not an import statement: the API is no dependency of the package's other
        # modules, and the workflow's code inputs (found by walking import statements,
        # aedmp.config_support.module_sources) must not make every rule depend on it.
        import importlib

        return getattr(importlib.import_module("aedmp.api"), name)
    raise AttributeError(f"module 'aedmp' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_API_NAMES})
