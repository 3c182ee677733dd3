"""ROS-free camera model: field of view, pose noise, stable-pose classification, faults."""

from .model import (NOT_AT_REST, CameraModel, Observation, PartShape, TruePart,
                    axis_angle_matrix, observe)

__all__ = ['NOT_AT_REST', 'CameraModel', 'PartShape', 'TruePart', 'Observation', 'observe',
           'axis_angle_matrix']
