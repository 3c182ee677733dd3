"""ROS-free workcell model: SCARA kinematics (and, in later modules, gripper, belt, parts)."""

from .kinematics import (JointTrajectory, ScaraGeometry, UnreachableError, forward_kinematics,
                         inverse_kinematics, jaw_yaw_choice, plan_joint_motion)

__all__ = ['ScaraGeometry', 'UnreachableError', 'JointTrajectory', 'forward_kinematics',
           'inverse_kinematics', 'jaw_yaw_choice', 'plan_joint_motion']
