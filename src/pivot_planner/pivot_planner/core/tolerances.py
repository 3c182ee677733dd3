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
The one set of numerical tolerances of the planner core.

All lengths are relative to the part's size (the diagonal of its bounding box), so the same
tolerances work for a part in metres and for one in millimetres.
"""

from dataclasses import dataclass

__all__ = ['Tolerances', 'DEFAULT_TOLERANCES']


@dataclass(frozen=True)
class Tolerances:
    """Numerical tolerances; lengths are fractions of the part's bounding-box diagonal."""

    # Hull triangles whose normals differ by less than this angle [rad] and whose vertices lie
    # within coplanar_distance of each other's plane are merged into one planar facet.
    coplanar_angle: float = 1e-5
    coplanar_distance: float = 1e-7
    # A triangle whose area is below (degenerate_area * diagonal)^2 is degenerate and removed.
    degenerate_area: float = 1e-9
    # A facet is a stable pose when the projected COG lies at least this far inside it.
    stability_margin: float = 1e-9
    # Stable poses s, f with |s x f| below this are parallel or anti-parallel: no pivot axis.
    parallel_sine: float = 1e-9
    # Vertices within this distance of the grasp plane are taken as lying in it.
    plane_distance: float = 1e-10
    # Lambda-intervals shorter than this are measure-zero contacts (edges met end-on) and dropped.
    interval_length: float = 1e-9
    # Two required friction coefficients closer than this are equal (capturing-grasp search).
    friction: float = 1e-9
    # Grasp intervals whose required friction is within this of the least are equally optimal
    # (the longest run of them is chosen). Float32 STL vertices put about 1e-7 of noise on
    # the required friction of a face parallel to the axis, enough to make a zero-length
    # interval look better than a long one.
    friction_tie: float = 1e-6
    # A rotation about the COG is a symmetry of the part when it moves every surface point to
    # within this distance of the surface (core/symmetry.py).
    symmetry_distance: float = 1e-3
    # [rad] Stable-pose normals and rotation axes closer than this are the same under symmetry.
    symmetry_angle: float = 5e-3
    # An n-fold axis is continuous (axisymmetric, yaw free) when n is at least this and every
    # rotation about it passes the symmetry test (core/symmetry.py).
    axisymmetric_fold: int = 16


DEFAULT_TOLERANCES = Tolerances()
