"""Part model: a validated polyhedral solid with its centre of gravity.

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
from .errors import InvalidArgumentError, InvalidMeshError, PartFileError
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['PartModel', 'load_part', 'part_from_arrays', 'winding_number', 'SUPPORTED_FORMATS']

SUPPORTED_FORMATS = ('stl', 'obj', 'ply', 'off')


def _frozen(array, dtype):
    array = np.array(array, dtype=dtype)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class PartModel:
    """A validated polyhedral part.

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
        """Number of planar faces (coplanar, edge-connected triangles merged)."""
        return len(self.face_normals)

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)


def load_part(path: str, scale: float = 1.0, com: Optional[Sequence[float]] = None,
              tolerances: Tolerances = DEFAULT_TOLERANCES) -> PartModel:
    """Load and validate a part from an STL, OBJ, PLY or OFF file.

    ``scale`` multiplies every coordinate (and ``com`` is given in the scaled units).
    Raises PartFileError or InvalidMeshError naming the problem.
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
    if os.path.getsize(path) == 0:
        raise PartFileError(f'mesh file is empty: {path!r}')
    try:
        loaded = trimesh.load(path, file_type=extension, force='mesh', process=False)
    except Exception as error:  # trimesh raises many types for a corrupt file
        raise PartFileError(f'cannot read mesh file {path!r}: {error}') from error
    vertices = np.asarray(getattr(loaded, 'vertices', np.zeros((0, 3))), dtype=np.float64)
    triangles = np.asarray(getattr(loaded, 'faces', np.zeros((0, 3))), dtype=np.int64)
    if len(triangles) == 0 or len(vertices) == 0:
        raise PartFileError(f'mesh file has no triangles: {path!r}')
    return part_from_arrays(vertices, triangles, scale=scale, com=com, source=path,
                            tolerances=tolerances)


def part_from_arrays(vertices, triangles, scale: float = 1.0,
                     com: Optional[Sequence[float]] = None, source: str = '<arrays>',
                     tolerances: Tolerances = DEFAULT_TOLERANCES) -> PartModel:
    """Validate a triangle mesh given as arrays and build its part model.

    vertices : (n, 3) float
    triangles : (k, 3) int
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
    triangles = triangles.astype(np.int64)
    if triangles.min() < 0 or triangles.max() >= len(vertices):
        raise InvalidMeshError(f'{source}: triangle indices outside 0..{len(vertices) - 1}')
    vertices = vertices * scale

    mesh = trimesh.Trimesh(vertices, triangles, process=False)
    mesh.merge_vertices()
    size = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    if size <= 0.0:
        raise InvalidMeshError(f'{source}: all vertices coincide (zero volume)')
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
        raise InvalidMeshError(f'{source}: zero volume ({volume:.3g})')
    if volume < 0.0:
        warnings.append(f'inverted triangle winding repaired (signed volume was {volume:.6g})')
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
    inside = abs(winding_number(vertices, triangles, com_point)) > 0.5
    if not inside:
        warnings.append(f'centre of gravity {com_point.tolist()} lies outside the part itself; '
                        f'an accessible grasp is then not guaranteed (paper Sec. VII)')
    triangle_face, face_normals = _planar_faces(mesh, normals, tolerances)
    offsets = np.einsum('ij,ij->i', normals, vertices[triangles[:, 0]] - com_point)
    star_shaped = bool((offsets >= -tolerances.coplanar_distance * size).all())
    return PartModel(
        source=source,
        vertices=_frozen(vertices, np.float64),
        triangles=_frozen(triangles, np.int64),
        triangle_normals=_frozen(normals, np.float64),
        triangle_face=_frozen(triangle_face, np.int64),
        face_normals=_frozen(face_normals, np.float64),
        com=_frozen(com_point, np.float64),
        volume=float(volume),
        size=size,
        com_inside_part=bool(inside),
        star_shaped=star_shaped,
        triangle_neighbours=_frozen(edge_triangles(triangles), np.int64),
        warnings=tuple(warnings),
    )


def winding_number(vertices, triangles, point) -> float:
    """Generalised winding number of a closed mesh about ``point`` (1 inside, 0 outside).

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
