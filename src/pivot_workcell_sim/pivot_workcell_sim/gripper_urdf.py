# Copyright 2026 pivot_feeder_ws maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The workcell's URDF with the gripper built from its description (core.gripper).

urdf/scara_pivot_gripper.urdf is the template: the arm, the palm and the joints as they are;
the fingers' and pads' shapes, the pads' inertia and the fingers' stroke are set here from
the GripperModel, so that the simulated jaws are the ones the planner and the executor
reason about. A square pad is a box (its sides horizontal and vertical at rest), a round one
a cylinder about the closing axis.
"""

import math
import xml.etree.ElementTree as ElementTree

from pivot_planner.core.gripper import GripperModel

__all__ = ['gripper_urdf', 'FINGER_LINKS', 'PAD_LINKS']

# link -> its side: +1 for the left jaw (closing along -y), -1 for the right one
FINGER_LINKS = {'finger_l': 1.0, 'finger_r': -1.0}
PAD_LINKS = {'pad_l': 1.0, 'pad_r': -1.0}
FINGER_JOINTS = ('jf_l', 'jf_r')
PAD_JOINTS = {'pad_l': 'jp_l', 'pad_r': 'jp_r'}


def _numbers(*values):
    return ' '.join(f'{v:.9g}' for v in values)


def _find(root, tag, name):
    for element in root.findall(tag):
        if element.get('name') == name:
            return element
    raise ValueError(f'the URDF template has no {tag} {name!r}')


def _set_shape(element, xyz, rpy, geometry_tag, attributes):
    """Replace the origin and geometry of a <visual> or <collision>."""
    for child in list(element):
        if child.tag in ('origin', 'geometry'):
            element.remove(child)
    origin = ElementTree.SubElement(element, 'origin', xyz=_numbers(*xyz))
    if rpy is not None:
        origin.set('rpy', _numbers(*rpy))
    geometry = ElementTree.SubElement(element, 'geometry')
    ElementTree.SubElement(geometry, geometry_tag, {k: _numbers(*v) if isinstance(v, tuple)
                                                    else _numbers(v)
                                                    for k, v in attributes.items()})


def gripper_urdf(template: str, gripper: GripperModel) -> str:
    """
    Return the URDF text of ``template`` with the fingers and pads of ``gripper``.

    The pads are the gripper's mounted pads.
    """
    root = ElementTree.fromstring(template)
    pad = gripper.mounted_pad
    thickness = gripper.pad_thickness
    finger = gripper.finger
    for joint_name in FINGER_JOINTS:
        limit = _find(root, 'joint', joint_name).find('limit')
        limit.set('upper', _numbers(gripper.max_opening / 2))
    for link_name, side in PAD_LINKS.items():
        link = _find(root, 'link', link_name)
        inertial = link.find('inertial')
        inertial.find('origin').set('xyz', _numbers(0.0, side * thickness / 2, 0.0))
        inertial.find('mass').set('value', _numbers(gripper.pad_mass))
        inertia = inertial.find('inertia')
        for axis in ('ixx', 'iyy', 'izz'):
            inertia.set(axis, _numbers(gripper.pad_inertia))
        for kind in ('visual', 'collision'):
            if pad.shape == 'square':
                _set_shape(link.find(kind), (0.0, side * thickness / 2, 0.0), None, 'box',
                           {'size': (pad.size, thickness, pad.size)})
            else:   # a cylinder's axis is its z: turned onto the closing axis y
                _set_shape(link.find(kind), (0.0, side * thickness / 2, 0.0),
                           (math.pi / 2, 0.0, 0.0), 'cylinder',
                           {'radius': pad.size / 2, 'length': thickness})
    for link_name, side in FINGER_LINKS.items():
        # The finger's frame is the palm's; its pad's bearing lies axis_depth below it.
        pad_link = 'pad_l' if side > 0 else 'pad_r'
        axis_depth = -float(_find(root, 'joint', PAD_JOINTS[pad_link]).find('origin')
                            .get('xyz').split()[2])
        centre = (0.0, side * (thickness + finger.thickness / 2),
                  -(axis_depth - finger.lowest - finger.length / 2))
        link = _find(root, 'link', link_name)
        for kind in ('visual', 'collision'):
            _set_shape(link.find(kind), centre, None, 'box',
                       {'size': (finger.width, finger.thickness, finger.length)})
    return ElementTree.tostring(root, encoding='unicode')
