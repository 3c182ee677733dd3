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
The cell's pivot gripper as one description: jaws, fingers, pad bearings and the pad set.

Read from a gripper YAML (config/gripper.yaml, installed to share/pivot_planner/config) by
the planner, pivot-plan, the executor and the workcell sim; no other module holds a number
of it. Everything is in SI units (m, N, kg). ``gripper_limits`` derives the planner's
GripperLimits, in the part's length unit, from the mounted pads.
"""

from dataclasses import asdict, dataclass, replace
import math
import os
from typing import Any, Dict, Mapping, Optional, Tuple

import yaml

from .errors import PivotPlannerError
from .grasp_plane import GripperLimits
from .pad_seating import OpenJaws

__all__ = ['GripperFileError', 'Pad', 'FingerGeometry', 'GripperModel', 'PAD_SHAPES',
           'read_gripper', 'gripper_from_dict', 'gripper_to_dict', 'default_gripper_file',
           'cell_gripper', 'gripper_limits', 'transfer_grasp_limits', 'NEUTRAL_HANG']

PAD_SHAPES = ('square', 'round')
# [m] a grasp this close to the COG hangs neutrally: no pendulum (the bearing dampers are off,
# and a transfer grasp keeps the COG at least this far below its axis).
NEUTRAL_HANG = 1e-3


class GripperFileError(PivotPlannerError):
    """A gripper description is unreadable, misses a field, has an unknown one or a bad value."""


@dataclass(frozen=True)
class Pad:
    """One fingertip pad of the set, its face centred on the grasp axis."""

    name: str
    shape: str      # 'square' (sides horizontal and vertical at rest) or 'round'
    size: float     # [m] a square's side, a round pad's diameter

    @property
    def half_height(self) -> float:
        """[m] how far the pad reaches below the axis at rest."""
        return 0.5 * self.size

    @property
    def reach(self) -> float:
        """[m] how far the pad reaches from the axis turned any way on its bearing."""
        return self.size / math.sqrt(2.0) if self.shape == 'square' else 0.5 * self.size


@dataclass(frozen=True)
class FingerGeometry:
    """The finger behind each pad, outward from the pad's back along the closing axis [m]."""

    width: float       # across the closing direction
    thickness: float   # along the closing direction
    length: float      # vertical
    lowest: float      # its lower end above the grasp axis


@dataclass(frozen=True)
class GripperModel:
    """The pivot gripper with one pair of pads of its set mounted (SI units)."""

    name: str
    max_opening: float          # [m] largest distance between the pad faces
    opening_clearance: float    # [m] the open jaws clear each contact by this before closing
    min_squeeze: float          # [N]
    max_squeeze: float          # [N]
    finger: FingerGeometry
    pad_inertia: float          # [kg m^2] each pad (and rotor) about its bearing
    bearing_damping: float      # [N m s/rad] the dampers' own setting
    min_hang_distance: float    # [m] least lambda of a grasp
    min_start_lever: float      # [m] least lambda sin(turn) for a turn over 90 deg
    pad_thickness: float        # [m]
    pad_mass: float             # [kg] each
    table_clearance: float      # [m] the pads' lowest point above the table at a grasp
    contact_edge_margin: float  # [m] least distance of a contact from its face's edges
    pads: Tuple[Pad, ...]       # the set the cell offers
    mounted: str                # name of the pads fitted
    # Grasps keep half the mounted pads' size from their faces' concave edges (GripperLimits.
    # pad_clearance): the pad choice's seated score (with_seated_pads), not a YAML setting.
    seated: bool = False

    def __post_init__(self):
        for name in ('max_opening', 'min_squeeze', 'max_squeeze', 'pad_inertia',
                     'pad_thickness', 'pad_mass'):
            _check(name, getattr(self, name), positive=True)
        for name in ('opening_clearance', 'bearing_damping', 'min_hang_distance',
                     'min_start_lever', 'table_clearance', 'contact_edge_margin'):
            _check(name, getattr(self, name))
        for name in ('width', 'thickness', 'length'):
            _check(f'fingers.{name}', getattr(self.finger, name), positive=True)
        _check('fingers.lowest', self.finger.lowest)
        if self.min_squeeze > self.max_squeeze:
            raise GripperFileError(f'jaws.min_squeeze {self.min_squeeze} N exceeds '
                                   f'jaws.max_squeeze {self.max_squeeze} N')
        if self.max_contact_distance <= 0.0:
            raise GripperFileError(f'jaws.max_opening {self.max_opening} m leaves no room '
                                   f'for jaws.opening_clearance {self.opening_clearance} m '
                                   f'on both sides')
        if not self.pads:
            raise GripperFileError('pads.set names no pad')
        for pad in self.pads:
            if pad.shape not in PAD_SHAPES:
                raise GripperFileError(f'pads.set.{pad.name}.shape must be one of '
                                       f'{", ".join(PAD_SHAPES)}, got {pad.shape!r}')
            _check(f'pads.set.{pad.name}.size', pad.size, positive=True)
            if pad.reach > pad.half_height + self.table_clearance:
                raise GripperFileError(
                    f'pads.table_clearance {self.table_clearance} m is less than pad '
                    f'{pad.name!r} reaches below its rest height when it turns on its bearing '
                    f'({pad.reach - pad.half_height:.4g} m): it would touch the table')
            if pad.reach >= self.finger.lowest:
                raise GripperFileError(f'pad {pad.name!r} ({pad.size} m) turning on its '
                                       f'bearing would strike its finger, '
                                       f'fingers.lowest {self.finger.lowest} m above the axis')
        self.pad(self.mounted)

    # -- the pads ----------------------------------------------------------------------------
    @property
    def pad_names(self) -> Tuple[str, ...]:
        return tuple(pad.name for pad in self.pads)

    def pad(self, name: str) -> Pad:
        """Return the pad of the set called ``name``; GripperFileError naming the set otherwise."""
        for pad in self.pads:
            if pad.name == name:
                return pad
        raise GripperFileError(f'no pads {name!r} in the set of gripper {self.name!r}; it '
                               f'offers {", ".join(self.pad_names)}')

    @property
    def mounted_pad(self) -> Pad:
        return self.pad(self.mounted)

    def with_pads(self, name: str) -> 'GripperModel':
        """Return the same gripper with the pads ``name`` of its set mounted."""
        self.pad(name)
        return replace(self, mounted=name)

    def with_seated_pads(self) -> 'GripperModel':
        """
        Return the same gripper whose grasps leave its pads room to seat.

        Each contact at least half the mounted pad's size from its face's concave edges:
        nearer, the pad would bear on the part where it stands in front of the face (a
        T-profile's flange over its stem) instead of on the face. Half the size, not the reach
        of a pad turned 45 deg on its bearing: 4 mm pads gripping a T-profile's stem 2.1 mm
        below its flange fed 10 of 12 parts (the reach, 2.8 mm, would refuse that grasp).
        """
        return replace(self, seated=True)

    # -- what the planner and the executor need ----------------------------------------------
    @property
    def max_contact_distance(self) -> float:
        """[m] the largest distance of two contacts that the open jaws still clear."""
        return self.max_opening - 2.0 * self.opening_clearance

    @property
    def min_axis_height(self) -> float:
        """[m] least height of the grasp axis above the table: the mounted pads clear it."""
        return self.mounted_pad.half_height + self.table_clearance


def _check(name, value, positive=False):
    name = _YAML_NAMES.get(name, name)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
        kind = 'a positive' if positive else 'a non-negative'
        raise GripperFileError(f'{name} must be {kind} finite number, got {value!r}')


def transfer_grasp_limits(model: GripperModel, unit: float = 1.0) -> GripperLimits:
    """
    Return the limits of ``model``'s transfer grasps, in a length unit of ``unit`` metres.

    They are core.transfer_grasps.transfer_limits of its pivot-grasp limits, with the pads
    seated (core.pad_seating: the mounted pads' size, shape and thickness). A transfer prefers the
    largest hang, so without it the axis climbs to the top of whatever it grasps: on the
    differential's bevel pinion, 1.2 mm below the top of its 8 mm stub shaft, where the lower
    half of a 12 mm pad meets the gear under the shaft, and the part slipped from 2 of 3
    transfers in PyBullet. A transfer is tried on a few poses only, so the check costs little
    even for a part whose pivot matrix it would make too slow.
    """
    from .transfer_grasps import transfer_limits
    limits = transfer_limits(gripper_limits(model, unit), NEUTRAL_HANG / unit)
    pad = model.mounted_pad
    return replace(limits, pad_half_size=pad.half_height / unit,
                   pad_depth=model.pad_thickness / unit, pad_square=pad.shape == 'square')


def gripper_limits(model: GripperModel, unit: float = 1.0) -> GripperLimits:
    """
    Return the planner's limits for ``model`` with its mounted pads.

    In a length unit of ``unit`` metres (a part definition's ``units``: 0.001 for a part planned
    in mm).
    """
    if not unit > 0.0 or not math.isfinite(unit):
        raise GripperFileError(f'length unit must be a positive number of metres, '
                               f'got {unit!r}')
    margin = model.contact_edge_margin
    pad, finger = model.mounted_pad, model.finger
    jaws = OpenJaws(clearance=model.opening_clearance / unit, pad_half_size=pad.half_height / unit,
                    pad_thickness=model.pad_thickness / unit,
                    finger_half_width=0.5 * finger.width / unit,
                    finger_thickness=finger.thickness / unit, finger_lowest=finger.lowest / unit)
    return GripperLimits(max_opening=model.max_contact_distance / unit,
                         fingertip_radius=margin / unit if margin > 0.0 else None,
                         pad_clearance=pad.half_height / unit if model.seated else None,
                         min_axis_height=model.min_axis_height / unit,
                         min_hang_distance=model.min_hang_distance / unit,
                         min_start_lever=model.min_start_lever / unit, open_jaws=jaws)


# -- the YAML ------------------------------------------------------------------------------
# section -> {YAML key: GripperModel field}
_SECTIONS = {
    'jaws': {'max_opening': 'max_opening', 'opening_clearance': 'opening_clearance',
             'min_squeeze': 'min_squeeze', 'max_squeeze': 'max_squeeze'},
    'bearing': {'inertia': 'pad_inertia', 'damping': 'bearing_damping',
                'min_hang_distance': 'min_hang_distance', 'min_start_lever': 'min_start_lever'},
    'pads': {'thickness': 'pad_thickness', 'mass': 'pad_mass',
             'table_clearance': 'table_clearance', 'contact_edge_margin': 'contact_edge_margin',
             'set': None, 'mounted': None},
}
_YAML_NAMES = {field_name: f'{section}.{key}' for section, keys in _SECTIONS.items()
               for key, field_name in keys.items() if field_name is not None}
_FINGER_KEYS = ('width', 'thickness', 'length', 'lowest')
_PAD_KEYS = ('shape', 'size')


def _mapping(value, where, keys, source):
    if not isinstance(value, Mapping):
        raise GripperFileError(f'{source}: {where} must be a mapping, got {value!r}')
    unknown = [str(k) for k in value if k not in keys]
    if unknown:
        raise GripperFileError(f'{source}: unknown key(s) {", ".join(unknown)} in {where}; '
                               f'known: {", ".join(keys)}')
    missing = [k for k in keys if k not in value]
    if missing:
        raise GripperFileError(f'{source}: {where} misses {", ".join(missing)}')
    return value


def _number(value, where, source):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise GripperFileError(f'{source}: {where} must be a number, got {value!r}')
    return float(value)


def gripper_from_dict(data: Any, source: str = 'gripper') -> GripperModel:
    """
    Return the gripper described by ``data`` (the YAML's mapping).

    GripperFileError names the field on a missing, unknown or bad one.
    """
    top = ('name', 'jaws', 'fingers', 'bearing', 'pads')
    data = _mapping(data, 'the description', top, source)
    if not isinstance(data['name'], str) or not data['name']:
        raise GripperFileError(f'{source}: name must be a non-empty string, '
                               f'got {data["name"]!r}')
    fields: Dict[str, Any] = {'name': data['name']}
    for section, keys in _SECTIONS.items():
        values = _mapping(data[section], section, tuple(keys), source)
        for key, field_name in keys.items():
            if field_name is not None:
                fields[field_name] = _number(values[key], f'{section}.{key}', source)
    fingers = _mapping(data['fingers'], 'fingers', _FINGER_KEYS, source)
    fields['finger'] = FingerGeometry(**{k: _number(fingers[k], f'fingers.{k}', source)
                                         for k in _FINGER_KEYS})
    pad_set = data['pads']['set']
    if not isinstance(pad_set, Mapping) or not pad_set:
        raise GripperFileError(f'{source}: pads.set must map pad names to their shape and '
                               f'size, got {pad_set!r}')
    pads = []
    for name, pad in pad_set.items():
        where = f'pads.set.{name}'
        pad = _mapping(pad, where, _PAD_KEYS, source)
        pads.append(Pad(name=str(name), shape=pad['shape'],
                        size=_number(pad['size'], f'{where}.size', source)))
    fields['pads'] = tuple(pads)
    fields['mounted'] = str(data['pads']['mounted'])
    try:
        return GripperModel(**fields)
    except GripperFileError as error:
        raise GripperFileError(f'{source}: {error}') from None


def gripper_to_dict(model: GripperModel) -> Dict[str, Any]:
    """Return the YAML mapping of ``model`` (gripper_from_dict's inverse)."""
    values = asdict(model)
    document: Dict[str, Any] = {'name': model.name}
    for section, keys in _SECTIONS.items():
        document[section] = {key: values[field_name] for key, field_name in keys.items()
                             if field_name is not None}
    document['fingers'] = dict(values['finger'])
    document['pads']['set'] = {pad.name: {'shape': pad.shape, 'size': pad.size}
                               for pad in model.pads}
    document['pads']['mounted'] = model.mounted
    return document


def read_gripper(path: str) -> GripperModel:
    """Return the gripper described by the YAML file ``path``."""
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except (OSError, yaml.YAMLError) as error:
        raise GripperFileError(f'cannot read gripper description {path!r}: {error}') from None
    return gripper_from_dict(data, path)


def default_gripper_file() -> str:
    """
    Return the cell's gripper description file.

    Installed in share/pivot_planner/config (the source tree's when the package is not
    installed).
    """
    try:
        from ament_index_python.packages import (PackageNotFoundError,
                                                 get_package_share_directory)
        try:
            return os.path.join(get_package_share_directory('pivot_planner'), 'config',
                                'gripper.yaml')
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.normpath(os.path.join(here, '..', '..', 'config', 'gripper.yaml'))


_CELL_GRIPPER: Optional[GripperModel] = None


def cell_gripper() -> GripperModel:
    """Return the cell's gripper (default_gripper_file), read once."""
    global _CELL_GRIPPER
    if _CELL_GRIPPER is None:
        _CELL_GRIPPER = read_gripper(default_gripper_file())
    return _CELL_GRIPPER
