"""aedmp: reproduction of *Efficient movement representation by embedding Dynamic
Movement Primitives in Deep Autoencoders* (Chen, Bayer, Urban, van der Smagt).

Layers, each importing only from the ones before it:
``data`` (CMU ASF/AMC files → normalised 50-channel datasets) → ``dmp`` (the batched,
differentiable DMP core) → ``models`` (autoencoder, AE-DMP, baselines) →
``experiments`` → ``figures`` → ``report``; ``cli`` sits on top.
"""

__version__ = "0.1.0"
