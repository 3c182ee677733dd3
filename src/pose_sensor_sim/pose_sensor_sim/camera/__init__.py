"""ROS-free camera model: field of view, pose noise and detection faults."""

from .model import CameraModel, TruePart, Observation, observe

__all__ = ['CameraModel', 'TruePart', 'Observation', 'observe']
