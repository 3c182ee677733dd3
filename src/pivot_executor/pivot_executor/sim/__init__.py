"""ROS-free workcell model: SCARA kinematics, parts as PyBullet bodies."""

from .part_body import (PartBody, create_part_body, inertial_properties, part_pose,
                        part_velocity, set_part_pose)
from .kinematics import (JointTrajectory, ScaraGeometry, UnreachableError, forward_kinematics,
                         inverse_kinematics, jaw_yaw_choice, plan_joint_motion)

__all__ = ['PartBody', 'create_part_body', 'inertial_properties', 'part_pose', 'part_velocity',
           'set_part_pose', 'ScaraGeometry', 'UnreachableError', 'JointTrajectory', 'forward_kinematics',
           'inverse_kinematics', 'jaw_yaw_choice', 'plan_joint_motion']
