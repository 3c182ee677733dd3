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
Part definitions: one YAML file per part type in a parts library directory.

A definition names its mesh (relative to the YAML), the mesh units in metres, an optional
COG override, the friction coefficient, the density, the default target pose and, optionally,
the gripper pads to mount for it (``pads: 9mm``; else the cell picks them, core.pad_choice).
Meshes are read only from inside the library directory: a name that resolves outside it (``..``, an
absolute path, a symlink out) is refused.
"""

from dataclasses import dataclass
import difflib
import math
import os
from typing import Optional, Tuple

import numpy as np
import yaml

from .errors import InvalidArgumentError, PartFileError, PartScaleError
from .orientation import check_yaw
from .part_model import SUPPORTED_FORMATS, PartModel, load_part
from .stable_poses import StablePose, stable_poses
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['PartDefinition', 'PathOutsideLibraryError', 'read_definition', 'list_definitions',
           'check_library_dir',
           'load_definition_part', 'LibraryPart', 'load_library_part', 'DEFINITION_KEYS',
           'METRE_SIZE_RANGE']

# Every key a part definition may have; any other key is refused (a misspelled ``unit:``
# would otherwise leave the default units of 1 m per mesh unit: a 60 m part).
DEFINITION_KEYS = ('mesh', 'units', 'com', 'mu', 'density', 'default_target_pose',
                   'default_target_yaw', 'min_margin', 'pads')
# [m] the sizes (bounding-box diagonal) of the parts a cell feeds: 0.1 mm to 10 m. A part
# outside is a units mistake (a mesh in mm read as metres is 1000 times too large).
METRE_SIZE_RANGE = (1e-4, 10.0)


class PathOutsideLibraryError(PartFileError):
    """A part definition names a file outside the parts library directory."""


@dataclass(frozen=True)
class PartDefinition:
    """One part type of the library (lengths of ``com`` in mesh units)."""

    part_id: str
    definition_file: str
    mesh_file: str                  # absolute, resolved, inside the library
    mesh_name: str                  # as written in the YAML
    units: float                    # metres per mesh unit
    com: Optional[Tuple[float, float, float]]
    mu: float
    density: float                  # [kg/m^3]
    default_target_pose: int
    default_target_yaw: float       # [rad]
    min_margin: float               # drop stable poses with a smaller margin [mesh units]
    pads: Optional[str] = None      # the gripper's pads to mount for it (None: the cell picks)


def _inside(path: str, directory: str) -> bool:
    real_dir = os.path.realpath(directory)
    return os.path.commonpath([os.path.realpath(path), real_dir]) == real_dir


def read_definition(definition_file: str, library_dir: str) -> PartDefinition:
    """Read and check one part definition; raises PartFileError naming the problem."""
    if not _inside(definition_file, library_dir):
        raise PathOutsideLibraryError(f'part definition {definition_file!r} lies outside the '
                                      f'parts library {library_dir!r}')
    try:
        with open(definition_file, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except (OSError, yaml.YAMLError) as error:
        raise PartFileError(f'cannot read part definition {definition_file!r}: {error}') from None
    if not isinstance(data, dict):
        raise PartFileError(f'part definition {definition_file!r} is not a YAML mapping')
    part_id = os.path.splitext(os.path.basename(definition_file))[0]
    for key in data:
        if key not in DEFINITION_KEYS:
            close = difflib.get_close_matches(str(key), DEFINITION_KEYS, n=1)
            hint = f'did you mean {close[0]!r}? ' if close else ''
            raise PartFileError(f'{definition_file}: unknown key {key!r}; {hint}'
                                f'the keys are {", ".join(DEFINITION_KEYS)}')
    mesh_name = data.get('mesh')
    if not isinstance(mesh_name, str) or not mesh_name:
        raise PartFileError(f'{definition_file}: "mesh" must name a mesh file, got {mesh_name!r}')
    if os.path.isabs(mesh_name) or '..' in mesh_name.replace('\\', '/').split('/'):
        raise PathOutsideLibraryError(f'{definition_file}: mesh {mesh_name!r} must be a '
                                      f'relative path inside the parts library')
    mesh_file = os.path.join(os.path.dirname(definition_file), mesh_name)
    if not _inside(mesh_file, library_dir):
        raise PathOutsideLibraryError(f'{definition_file}: mesh {mesh_name!r} resolves outside '
                                      f'the parts library {library_dir!r}')
    if os.path.splitext(mesh_name)[1].lower().lstrip('.') not in SUPPORTED_FORMATS:
        raise PartFileError(f'{definition_file}: mesh {mesh_name!r} is not one of '
                            f'{", ".join(SUPPORTED_FORMATS)}')

    def number(key, default, low=None, positive=False):
        value = data.get(key, default)
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise PartFileError(f'{definition_file}: {key!r} must be a number, '
                                f'got {value!r}') from None
        if not math.isfinite(value) or (positive and value <= 0.0) or \
                (low is not None and value < low):
            raise PartFileError(f'{definition_file}: {key!r} out of range, got {value!r}')
        return value

    com = data.get('com')
    if com is not None:
        if not isinstance(com, (list, tuple)) or len(com) != 3:
            raise PartFileError(f'{definition_file}: "com" must be [x, y, z], got {com!r}')
        try:
            com = tuple(float(c) for c in com)
        except (TypeError, ValueError):
            raise PartFileError(f'{definition_file}: "com" must be numbers, got {com!r}') from None
        if not all(math.isfinite(c) for c in com):
            raise PartFileError(f'{definition_file}: "com" must be finite, got {list(com)}')
    try:
        yaw = check_yaw(data.get('default_target_yaw', 0.0), '"default_target_yaw"')
    except InvalidArgumentError as error:
        raise PartFileError(f'{definition_file}: {error}') from None
    pads = data.get('pads')
    if pads is not None and (not isinstance(pads, str) or not pads):
        raise PartFileError(f'{definition_file}: "pads" must name pads of the gripper\'s set '
                            f'(e.g. 9mm), got {pads!r}')
    target = data.get('default_target_pose', 0)
    if isinstance(target, bool) or not isinstance(target, int) or target < 0:
        raise PartFileError(f'{definition_file}: "default_target_pose" must be a pose id >= 0, '
                            f'got {target!r}')
    return PartDefinition(
        part_id=part_id, definition_file=os.path.realpath(definition_file),
        mesh_file=os.path.realpath(mesh_file), mesh_name=mesh_name,
        units=number('units', 1.0, positive=True), com=com,
        mu=number('mu', 0.5, low=0.0), density=number('density', 1000.0, positive=True),
        default_target_pose=target, default_target_yaw=yaw,
        min_margin=number('min_margin', 0.0, low=0.0), pads=pads)


def list_definitions(library_dir: str) -> Tuple[str, ...]:
    """Definition files of the library, sorted by part id."""
    if not os.path.isdir(library_dir):
        raise PartFileError(f'parts library directory not found: {library_dir!r}')
    return tuple(os.path.join(library_dir, name) for name in sorted(os.listdir(library_dir))
                 if name.endswith(('.yaml', '.yml')))


def check_library_dir(library_dir) -> Tuple[str, ...]:
    """
    Return the part ids of a parts library directory.

    Raise PartFileError unless it is a directory holding at least one part definition (what a
    node refuses at start-up).
    """
    if not isinstance(library_dir, str) or not library_dir:
        raise PartFileError(f'parts_dir must name a directory, got {library_dir!r}')
    if not os.path.isdir(library_dir):
        raise PartFileError(f'parts_dir {library_dir!r} is not a directory')
    try:
        files = list_definitions(library_dir)
    except OSError as error:
        raise PartFileError(f'parts_dir {library_dir!r} cannot be read: {error}') from None
    if not files:
        raise PartFileError(f'parts_dir {library_dir!r} holds no part definitions '
                            f'(*.yaml, one per part type)')
    return tuple(os.path.splitext(os.path.basename(f))[0] for f in files)


def load_definition_part(definition: PartDefinition, to_metres: bool = False,
                         tolerances: Tolerances = DEFAULT_TOLERANCES,
                         size_range=None) -> PartModel:
    """
    Return the part model of a definition, in mesh units or (``to_metres``) in metres.

    ``size_range`` as load_part's.
    """
    scale = definition.units if to_metres else 1.0
    com = None if definition.com is None else tuple(c * scale for c in definition.com)
    extra = {} if size_range is None else {'size_range': size_range}
    return load_part(definition.mesh_file, scale=scale, com=com, tolerances=tolerances,
                     **extra)


@dataclass(frozen=True)
class LibraryPart:
    """A validated library part in metres, with its stable poses."""

    definition: PartDefinition
    model: PartModel
    poses: Tuple[StablePose, ...]

    @property
    def mass(self) -> float:
        """[kg] at the definition's density."""
        return self.model.volume * self.definition.density

    @property
    def bounding_radius(self) -> float:
        """
        Return the largest distance [m] of a vertex from the COG.

        In any pose the part lies within this of its COG.
        """
        return float(np.max(np.linalg.norm(self.model.vertices - self.model.com, axis=1)))


def load_library_part(definition: PartDefinition,
                      tolerances: Tolerances = DEFAULT_TOLERANCES,
                      poses_of=stable_poses) -> LibraryPart:
    """
    Return the part of a definition in metres and its stable poses.

    The definition's min_margin, given in mesh units, is scaled alike; what every node of the
    cell works with. ``poses_of`` computes the poses as stable_poses does (the planner's
    result store reads them).
    """
    try:
        model = load_definition_part(definition, to_metres=True, tolerances=tolerances,
                                     size_range=METRE_SIZE_RANGE)
    except PartScaleError as error:
        raise PartScaleError(
            f'{definition.definition_file}: "units: {definition.units:g}" (metres per mesh '
            f'unit) makes the part {error.size:.3g} m across, outside the '
            f'{METRE_SIZE_RANGE[0]:g}..{METRE_SIZE_RANGE[1]:g} m a cell feeds; a mesh in mm '
            f'has "units: 0.001"', error.size) from None
    poses = poses_of(model, min_margin=definition.min_margin * definition.units,
                     tolerances=tolerances)
    if definition.default_target_pose >= len(poses):
        raise PartFileError(
            f'{definition.definition_file}: "default_target_pose: '
            f'{definition.default_target_pose}" does not exist: the part has {len(poses)} '
            f'stable poses (ids 0..{len(poses) - 1})')
    return LibraryPart(definition, model, poses)
