"""The 15-segment, 40-DoF body of truncated elliptical cones and its forward kinematics."""
from .model import (DOF, DOF_INDEX, FRAMES, MARKERS, N_DOF, N_MARKERS, N_SEGMENTS, SEGMENTS, BodyShape,
                    body_from_lengths, rest_pose)
from .kinematics import cones, fk_reference, forward_kinematics, markers, pose_cones, pose_markers, validity
