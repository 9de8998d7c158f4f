"""fasttrack: 3D human pose tracking with learned CRBM / imCRBM motion priors.

Data flow (one sub-package per stage)::

    motion/      mocap readers, resampling, retargeting, invariant representation, datasets
    body/        the 15-segment, 40-DoF body model and its forward kinematics
    models/      CRBM / imCRBM: CD-M training, free energy, Gibbs sampling, HDF5 io
    vision/      cameras, cone silhouettes, observations from video, likelihoods
    studio/      rendered multi-view video of mocap (the stand-in for a real rig)
    tracking/    particle filters, dynamics, the per-frame loop
    evaluation/  15-marker error, reports, plots, overlays
"""

__version__ = "0.1.0"
