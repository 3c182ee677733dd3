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
Part model: a validated polyhedral solid with its centre of gravity.

The mesh keeps the file's axes and origin; ``scale`` converts its units (0.001 for a mesh in
mm to metres). Triangles are grouped into planar faces (the paper's n faces), which are what
contacts are reported on.
"""

from dataclasses import dataclass, field
from functools import cached_property
import os
from typing import Optional, Sequence, Tuple

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .envelope_sweep import edge_triangles
from .errors import (InvalidArgumentError, InvalidMeshError, PartFileError, PartScaleError,
                     PartTooLargeError)
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['PartModel', 'load_part', 'part_from_arrays', 'winding_number', 'SUPPORTED_FORMATS',
           'SIZE_RANGE', 'MAX_TRIANGLES', 'MAX_FILE_BYTES']

SUPPORTED_FORMATS = ('stl', 'obj', 'ply', 'off')
# The sizes (bounding-box diagonal, in the scaled units) the core computes with: 1e-6 to 1e6
# units, a micrometre to a kilometre part in mm or in metres. Beyond, the vertex merging and
# the hull work in absolute floating-point steps (a part 1e12 across lost vertices, one 1e200
# across overflowed Qhull), and volumes overflow.
SIZE_RANGE = (1e-6, 1e6)
# The largest mesh accepted: 200,000 triangles load in a few seconds and some 0.5 GB (a
# 2.1M-triangle mesh took 250 s and 7.6 GB); a mesh file of more bytes is not read at all.
MAX_TRIANGLES = 200_000
MAX_FILE_BYTES = 256 * 1024 * 1024
_BINARY_STL_HEADER = 84      # 80 bytes of header, the uint32 triangle count
_BINARY_STL_TRIANGLE = 50    # bytes per triangle record


def _frozen(array, dtype):
    array = np.array(array, dtype=dtype)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class PartModel:
    """
    A validated polyhedral part.

    vertices : (n, 3) float   mesh vertices, file axes, scaled units
    triangles : (k, 3) int    counter-clockwise seen from outside
    triangle_normals : (k, 3) float   outward unit normals
    triangle_face : (k,) int  planar face id of each triangle
    face_normals : (f, 3) float   outward unit normal of each planar face
    com : (3,) float          centre of gravity
    triangle_neighbours : (k, 3) int   triangle across edge (v_e, v_e+1), -1 if none
    star_shaped: the COG lies on the inner side of every face plane (it is in the kernel)
    """

    source: str
    vertices: np.ndarray
    triangles: np.ndarray
    triangle_normals: np.ndarray
    triangle_face: np.ndarray
    face_normals: np.ndarray
    com: np.ndarray
    volume: float
    size: float
    com_inside_part: bool
    star_shaped: bool
    triangle_neighbours: np.ndarray = field(repr=False, default=None)  # (k, 3) int, -1: none
    warnings: Tuple[str, ...] = field(default=())

    @cached_property
    def relative_vertices(self) -> np.ndarray:
        """(n, 3) float: vertices minus the COG (the paper's part frame origin)."""
        relative = self.vertices - self.com
        relative.setflags(write=False)
        return relative

    @property
    def n_faces(self) -> int:
        """Return the number of planar faces (coplanar, edge-connected triangles merged)."""
        return len(self.face_normals)

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)


def load_part(path: str, scale: float = 1.0, com: Optional[Sequence[float]] = None,
              tolerances: Tolerances = DEFAULT_TOLERANCES,
              size_range: Tuple[float, float] = SIZE_RANGE,
              max_triangles: int = MAX_TRIANGLES) -> PartModel:
    """
    Load and validate a part from an STL, OBJ, PLY or OFF file.

    ``scale`` multiplies every coordinate (and ``com`` is given in the scaled units); the
    part's size at that scale must lie in ``size_range`` and the mesh have at most
    ``max_triangles`` triangles. Raises PartFileError or InvalidMeshError naming the problem.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise PartFileError(f'mesh file not found: {path!r}')
    if not os.path.isfile(path):
        raise PartFileError(f'mesh path is not a file: {path!r}')
    extension = os.path.splitext(path)[1].lower().lstrip('.')
    if extension not in SUPPORTED_FORMATS:
        raise PartFileError(f'unsupported mesh format {extension!r} of {path!r}; '
                            f'expected one of {", ".join(SUPPORTED_FORMATS)}')
    size = os.path.getsize(path)
    if size == 0:
        raise PartFileError(f'mesh file is empty: {path!r}')
    if size > MAX_FILE_BYTES:
        raise PartTooLargeError(f'mesh file {path!r} has {size} bytes, more than the '
                                f'{MAX_FILE_BYTES} the planner reads')
    _check_file_format(path, extension, size, max_triangles)
    try:
        loaded = trimesh.load(path, file_type=extension, force='mesh', process=False)
    except ImportError:
        # trimesh guesses the text encoding of undecodable bytes with an optional module.
        raise PartFileError(f'cannot read mesh file {path!r}: it is neither a binary nor a '
                            f'UTF-8 text {extension.upper()} file') from None
    except Exception as error:  # trimesh raises many types for a corrupt file
        raise PartFileError(f'cannot read mesh file {path!r}: {error}') from error
    vertices = np.asarray(getattr(loaded, 'vertices', np.zeros((0, 3))), dtype=np.float64)
    triangles = np.asarray(getattr(loaded, 'faces', np.zeros((0, 3))), dtype=np.int64)
    if len(triangles) == 0 or len(vertices) == 0:
        raise PartFileError(f'mesh file has no triangles: {path!r}')
    return part_from_arrays(vertices, triangles, scale=scale, com=com, source=path,
                            tolerances=tolerances, size_range=size_range,
                            max_triangles=max_triangles)


def _check_file_format(path, extension, size, max_triangles):
    """
    Refuse, before trimesh reads it, a file that is not of its extension's format.

    Or, for a binary STL, whose header counts too many triangles.
    """
    with open(path, 'rb') as stream:
        head = stream.read(65536)
    if extension == 'stl' and size >= _BINARY_STL_HEADER:
        count = int(np.frombuffer(head[80:84], dtype='<u4')[0])
        if size == _BINARY_STL_HEADER + _BINARY_STL_TRIANGLE * count:
            if count > max_triangles:
                raise PartTooLargeError(f'mesh file {path!r} has {count} triangles, more than '
                                        f'the {max_triangles} the planner accepts')
            return
    if extension == 'ply':
        if not head.startswith(b'ply'):
            raise PartFileError(f'cannot read mesh file {path!r}: not a PLY file (it does not '
                                f'start with "ply")')
        return
    # ASCII STL, OBJ and OFF are text.
    text = b'\x00' not in head
    if text:
        try:
            head.decode('utf-8')
        except UnicodeDecodeError as error:
            text = error.start > len(head) - 4   # a character cut by the 64 kB read
    if not text:
        kind = 'neither a binary STL (its size does not match the triangle count of its ' \
            'header) nor a text' if extension == 'stl' else 'not a UTF-8 text'
        raise PartFileError(f'cannot read mesh file {path!r}: it is {kind} '
                            f'{extension.upper()} file')
    if extension == 'stl' and not head.lstrip().lower().startswith(b'solid'):
        raise PartFileError(f'cannot read mesh file {path!r}: not an STL file (neither binary '
                            f'nor text starting with "solid")')


def part_from_arrays(vertices, triangles, scale: float = 1.0,
                     com: Optional[Sequence[float]] = None, source: str = '<arrays>',
                     tolerances: Tolerances = DEFAULT_TOLERANCES,
                     size_range: Tuple[float, float] = SIZE_RANGE,
                     max_triangles: int = MAX_TRIANGLES) -> PartModel:
    """
    Validate a triangle mesh given as arrays and build its part model.

    vertices : (n, 3) float
    triangles : (k, 3) int
    The part's size (bounding-box diagonal) at ``scale`` must lie within ``size_range``
    (PartScaleError), and it must have at most ``max_triangles`` (PartTooLargeError).
    """
    warnings = []
    scale = float(scale)
    if not np.isfinite(scale) or scale <= 0.0:
        raise InvalidArgumentError(f'scale must be a positive finite number, got {scale!r}')
    vertices = np.asanyarray(vertices, dtype=np.float64)
    triangles = np.asanyarray(triangles)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise InvalidMeshError(f'{source}: vertices must be a non-empty (n, 3) array, '
                               f'got shape {vertices.shape}')
    if triangles.ndim != 2 or triangles.shape[1] != 3 or len(triangles) == 0:
        raise InvalidMeshError(f'{source}: triangles must be a non-empty (k, 3) array, '
                               f'got shape {triangles.shape}')
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raise InvalidMeshError(f'{source}: {int(bad.sum())} vertices have NaN or infinite '
                               f'coordinates (first: vertex {index} = {vertices[index].tolist()})')
    if len(triangles) > max_triangles:
        raise PartTooLargeError(f'{source}: {len(triangles)} triangles, more than the '
                                f'{max_triangles} the planner accepts')
    triangles = triangles.astype(np.int64)
    if triangles.min() < 0 or triangles.max() >= len(vertices):
        raise InvalidMeshError(f'{source}: triangle indices outside 0..{len(vertices) - 1}')
    with np.errstate(over='ignore', invalid='ignore'):
        extent = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)) * scale)
        vertices = vertices * scale
    if extent == 0.0:
        raise InvalidMeshError(f'{source}: all vertices coincide (zero volume)')
    low, high = size_range
    if not (low <= extent <= high and np.isfinite(vertices).all()):
        raise PartScaleError(f'{source}: at scale {scale:g} the part is {extent:.3g} units '
                             f'across (bounding-box diagonal), outside the {low:g}..{high:g} '
                             f'the planner computes with (scale the mesh: --units, or a '
                             f'part definition\'s units)', extent)
    # Work on coordinates of magnitude about 1 (a power of two: scaling back is exact), as
    # trimesh merges vertices at an absolute 1e-8.
    unit = 2.0 ** np.ceil(np.log2(np.abs(vertices).max()))
    vertices = vertices / unit

    mesh = trimesh.Trimesh(vertices, triangles, process=False)
    mesh.merge_vertices()
    size = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    repeated = ((mesh.faces[:, 0] == mesh.faces[:, 1]) | (mesh.faces[:, 1] == mesh.faces[:, 2])
                | (mesh.faces[:, 0] == mesh.faces[:, 2]))
    if repeated.all():
        raise InvalidMeshError(f'{source}: every triangle is degenerate (zero volume)')
    if repeated.any():
        # A triangle with a repeated vertex adds no surface and would double-count its edge.
        mesh.update_faces(~repeated)
    _check_closed_manifold(mesh, source)
    n_bodies, _ = connected_components(
        _adjacency_matrix(mesh.face_adjacency, len(mesh.faces)), directed=False)
    if n_bodies > 1:
        raise InvalidMeshError(f'{source}: mesh has {n_bodies} disconnected bodies; '
                               f'a part must be one solid')
    if not mesh.is_winding_consistent:
        raise InvalidMeshError(f'{source}: inconsistent triangle winding (some triangles '
                               f'face inwards and some outwards)')
    # Zero-area slivers close the surface topologically but have no normal: the checks above
    # keep them, the geometry below does not.
    flat = mesh.area_faces <= (tolerances.degenerate_area * size) ** 2
    if repeated.any() or flat.any():
        warnings.append(f'removed {int(repeated.sum() + flat.sum())} degenerate triangles '
                        f'(zero area or repeated vertices)')
    if flat.all():
        raise InvalidMeshError(f'{source}: every triangle is degenerate (zero volume)')
    if flat.any():
        mesh.update_faces(~flat)
        mesh.remove_unreferenced_vertices()
    volume = _signed_volume(mesh.vertices, mesh.faces)
    if abs(volume) <= tolerances.degenerate_area * size ** 3:
        raise InvalidMeshError(f'{source}: zero volume ({volume * unit ** 3:.3g})')
    if volume < 0.0:
        warnings.append(f'inverted triangle winding repaired (signed volume was '
                        f'{volume * unit ** 3:.6g})')
        mesh.invert()
        volume = -volume

    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    triangles = np.asarray(mesh.faces, dtype=np.int64)
    normals = _triangle_normals(vertices, triangles)
    if com is None:
        com_point = _volume_centroid(vertices, triangles, volume)
    else:
        com_point = np.asanyarray(com, dtype=np.float64).reshape(-1)
        if com_point.shape != (3,) or not np.isfinite(com_point).all():
            raise InvalidArgumentError(f'com must be three finite numbers, got {com!r}')
        com_point = com_point / unit
    inside = abs(winding_number(vertices, triangles, com_point)) > 0.5
    if not inside:
        warnings.append(f'centre of gravity {(com_point * unit).tolist()} lies outside the '
                        f'part itself; an accessible grasp is then not guaranteed '
                        f'(paper Sec. VII)')
    triangle_face, face_normals = _planar_faces(mesh, normals, tolerances)
    offsets = np.einsum('ij,ij->i', normals, vertices[triangles[:, 0]] - com_point)
    star_shaped = bool((offsets >= -tolerances.coplanar_distance * size).all())
    return PartModel(
        source=source,
        vertices=_frozen(vertices * unit, np.float64),
        triangles=_frozen(triangles, np.int64),
        triangle_normals=_frozen(normals, np.float64),
        triangle_face=_frozen(triangle_face, np.int64),
        face_normals=_frozen(face_normals, np.float64),
        com=_frozen(com_point * unit, np.float64),
        volume=float(volume * unit ** 3),
        size=size * unit,
        com_inside_part=bool(inside),
        star_shaped=star_shaped,
        triangle_neighbours=_frozen(edge_triangles(triangles), np.int64),
        warnings=tuple(warnings),
    )


def winding_number(vertices, triangles, point) -> float:
    """
    Generalised winding number of a closed mesh about ``point`` (1 inside, 0 outside).

    vertices : (n, 3) float
    triangles : (k, 3) int
    point : (3,) float
    """
    corners = np.asanyarray(vertices, dtype=np.float64)[triangles] - np.asarray(point)
    lengths = np.linalg.norm(corners, axis=2)
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    la, lb, lc = lengths[:, 0], lengths[:, 1], lengths[:, 2]
    numerator = np.einsum('ij,ij->i', a, np.cross(b, c))
    denominator = (la * lb * lc + np.einsum('ij,ij->i', a, b) * lc
                   + np.einsum('ij,ij->i', b, c) * la + np.einsum('ij,ij->i', c, a) * lb)
    return float(np.arctan2(numerator, denominator).sum() / (2.0 * np.pi))


def _check_closed_manifold(mesh, source):
    edges = np.sort(mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    if (counts > 2).any():
        edge = unique[np.flatnonzero(counts > 2)[0]]
        raise InvalidMeshError(
            f'{source}: {int((counts > 2).sum())} non-manifold edges (shared by more than two '
            f'triangles; first: vertices {edge.tolist()} at {mesh.vertices[edge[0]].tolist()})')
    if (counts == 1).any():
        edge = unique[np.flatnonzero(counts == 1)[0]]
        raise InvalidMeshError(
            f'{source}: mesh is not watertight: {int((counts == 1).sum())} boundary edges '
            f'(first: vertices {edge.tolist()} at {mesh.vertices[edge[0]].tolist()})')


def _adjacency_matrix(pairs, n):
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    data = np.ones(len(pairs), dtype=np.int8)
    return coo_matrix((data, (pairs[:, 0], pairs[:, 1])), shape=(n, n))


def _triangle_normals(vertices, triangles):
    corners = vertices[triangles]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def _signed_volume(vertices, triangles):
    corners = np.asarray(vertices)[triangles]
    return float(np.einsum('ij,ij->i', corners[:, 0],
                           np.cross(corners[:, 1], corners[:, 2])).sum() / 6.0)


def _volume_centroid(vertices, triangles, volume):
    corners = vertices[triangles]
    tetra = np.einsum('ij,ij->i', corners[:, 0], np.cross(corners[:, 1], corners[:, 2])) / 6.0
    return (tetra[:, None] * corners.sum(axis=1) / 4.0).sum(axis=0) / volume


def _planar_faces(mesh, normals, tolerances):
    pairs = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    cosine = np.einsum('ij,ij->i', normals[pairs[:, 0]], normals[pairs[:, 1]])
    coplanar = pairs[cosine >= np.cos(tolerances.coplanar_angle)]
    _, labels = connected_components(_adjacency_matrix(coplanar, len(normals)), directed=False)
    # Renumber faces in order of their first triangle, so ids follow the file.
    _, first = np.unique(labels, return_index=True)
    order = np.argsort(first)
    renumber = np.empty_like(order)
    renumber[order] = np.arange(len(order))
    triangle_face = renumber[labels]
    areas = np.asarray(mesh.area_faces)
    face_normals = np.zeros((len(order), 3))
    np.add.at(face_normals, triangle_face, normals * areas[:, None])
    face_normals /= np.linalg.norm(face_normals, axis=1, keepdims=True)
    return triangle_face, face_normals
