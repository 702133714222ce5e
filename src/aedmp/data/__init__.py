"""The CMU data layer: download, ASF/AMC parsing, skeleton and forward kinematics,
preprocessing into the paper's 50-channel, normalised, 70-frame datasets.

Nothing in this package knows about DMPs or models.
"""
