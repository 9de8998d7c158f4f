"""The public Numba kernels, importable in one place (each lives beside the code that owns it).

Every kernel takes C-contiguous float64 arrays (masks uint8) and pre-drawn random numbers or
per-item counter-based keys, so results do not depend on the thread count. The public Python
functions beside them (``forward_kinematics``, ``log_likelihood``, ``predict`` ...) validate and
allocate; call the kernels directly only when you manage the arrays yourself.
"""
from .body.kinematics import cones_kernel, fk_kernel, pose_cones_validity_kernel, validity_kernel
from .models.predict import _predict_kernel as predict_kernel
from .models.cd import _cd_fused as cd_kernel
from .tracking.scoring import pose_likelihood_kernel
from .vision.likelihood import likelihood_kernel
from .vision.outline import outline_kernel
from .vision.project import project_kernel
from .vision.raster import counts_kernel, raster_kernel

__all__ = ["fk_kernel", "cones_kernel", "validity_kernel", "pose_cones_validity_kernel", "cd_kernel", "predict_kernel",
           "likelihood_kernel", "pose_likelihood_kernel", "project_kernel", "outline_kernel", "counts_kernel", "raster_kernel"]
