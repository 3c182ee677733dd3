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

"""Figures of planner results (ROS-free, matplotlib Agg)."""

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .core import settled_pose  # noqa: E402

__all__ = ['draw_matrix', 'draw_poses', 'draw_capture_regions']

MAX_DRAWN_POSES = 12


def _screen(points, axis, down):
    """
    Project onto a cavalier view of the part in its start pose.

    The axis runs left-right, up is -down and depth (the horizontal perpendicular to the axis)
    recedes up and to the right, so that envelopes running across the view direction stay
    visible.
    """
    depth = np.cross(down, axis)
    receding = 0.4 * (points @ depth)
    return np.column_stack([points @ axis + receding, -(points @ down) + receding])


def _edges(part):
    edges = np.sort(part.triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    keys, inverse = np.unique(edges, axis=0, return_inverse=True)
    faces = np.repeat(part.triangle_face, 3)
    # Feature edges only: those between different planar faces.
    first = np.full(len(keys), -1)
    crease = np.zeros(len(keys), bool)
    for index, key in enumerate(inverse.reshape(-1)):
        if first[key] < 0:
            first[key] = faces[index]
        elif first[key] != faces[index]:
            crease[key] = True
    return keys[crease]


def _draw_part(ax, part, edges, axis, down):
    projected = _screen(part.vertices - part.com, axis, down)
    for a, b in edges:
        ax.plot(projected[[a, b], 0], projected[[a, b], 1], color='0.6', lw=0.5)


def draw_matrix(matrix, path):
    """
    Draw the m x m figure like the paper's Fig. 8.

    Part in the start pose, the envelopes that achieve the transition (thick), the optimal grasp
    points (black) and the required friction.
    """
    m = matrix.m
    if m > MAX_DRAWN_POSES:
        fig, ax = plt.subplots(figsize=(8, 7))
        required = matrix.required_mu()
        image = ax.imshow(np.where(np.isfinite(required), required, np.nan), cmap='viridis')
        fig.colorbar(image, label='required friction coefficient')
        ax.set_xlabel('final pose')
        ax.set_ylabel('initial pose')
        ax.set_title(f'{m} stable poses: required friction (blank: no single grasp)')
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return
    part = matrix.part
    edges = _edges(part)
    fig, axes = plt.subplots(m, m, figsize=(2.1 * m, 2.1 * m), squeeze=False)
    for i in range(m):
        for j in range(m):
            ax = axes[i][j]
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_aspect('equal')
            if i == 0:
                ax.set_title(f'to {j}', fontsize=9)
            if j == 0:
                ax.set_ylabel(f'from {i}', fontsize=9)
            item = matrix.transitions[i][j]
            if item is None:
                ax.set_facecolor('0.92')
                continue
            down = matrix.poses[i].normal
            family = item.family
            axis = family.axis if family is not None else _any_horizontal(down)
            _draw_part(ax, part, edges, axis, down)
            if item.grasp is None:
                ax.text(0.95, 0.95, '-', transform=ax.transAxes, ha='right', va='top')
                continue
            for lo, hi in family.piece_bounds:
                upper = [family.contacts_at(v)[0] for v in (lo, hi)]
                lower = [family.contacts_at(v)[1] for v in (lo, hi)]
                for chain in (upper, lower):
                    flat = _screen(np.array(chain) - part.com, axis, down)
                    ax.plot(flat[:, 0], flat[:, 1], color='tab:blue', lw=2.0)
            contacts = np.array([item.grasp.contact_positive, item.grasp.contact_negative])
            flat = _screen(contacts - part.com, axis, down)
            ax.plot(flat[:, 0], flat[:, 1], 'k--', lw=0.6)
            ax.plot(flat[:, 0], flat[:, 1], 'ko', ms=4)
            colour = 'black' if item.feasible(matrix.mu) else 'red'
            ax.text(0.97, 0.97, f'{item.required_mu:.2f}', transform=ax.transAxes, ha='right',
                    va='top', fontsize=8, color=colour)
    fig.suptitle(f'Pivot grasps of {part.source.split("/")[-1]} at mu = {matrix.mu:g} '
                 f'(row: initial pose, column: final pose)', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_poses(part, poses, path):
    """One panel per stable pose: the part resting on its support facet (side view)."""
    shown = poses[:MAX_DRAWN_POSES * 2]
    columns = min(6, len(shown))
    rows = int(np.ceil(len(shown) / columns))
    fig, axes = plt.subplots(rows, columns, figsize=(2.4 * columns, 2.4 * rows), squeeze=False)
    edges = _edges(part)
    for ax in axes.ravel():
        ax.axis('off')
    for pose, ax in zip(shown, axes.ravel()):
        axis = _any_horizontal(pose.normal)
        _draw_part(ax, part, edges, axis, pose.normal)
        ax.axhline(-pose.com_height, color='k', lw=1.0)
        ax.plot([0.0], [0.0], 'r+', ms=8)
        ax.set_aspect('equal')
        ax.set_title(f'pose {pose.id}: h={pose.com_height:.3g}, margin={pose.margin:.2g}',
                     fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _any_horizontal(down):
    helper = np.eye(3)[int(np.argmin(np.abs(down)))]
    axis = np.cross(down, helper)
    return axis / np.linalg.norm(axis)


def _lambert(points):
    """Lambert azimuthal equal-area coordinates of unit vectors about +z (or -z): (k, 2)."""
    z = np.clip(points[:, 2] * np.sign(points[:, 2] + 1e-300), -1.0, 1.0)
    scale = np.sqrt(2.0 / (1.0 + z))
    return np.column_stack([points[:, 0] * scale, points[:, 1] * scale])


def draw_capture_regions(gauss, regions, path, pixels=360):
    """
    Draw the sphere of configurations like the paper's Fig. 10.

    Two equal-area discs (gravity with +z and with -z in the part frame), each pose's basin in
    its colour, its capture region darker and outlined by the Eq. 4 arcs, stable poses as dots
    and saddles as x.
    """
    colours = plt.get_cmap('tab10')
    figure, axes = plt.subplots(1, 2, figsize=(11, 5.6))
    grid = np.linspace(-np.sqrt(2.0), np.sqrt(2.0), pixels)
    x, y = np.meshgrid(grid, grid)
    rho2 = x ** 2 + y ** 2
    inside = rho2 <= 2.0
    for ax, sign in zip(axes, (1.0, -1.0)):
        factor = np.sqrt(np.clip(1.0 - rho2 / 4.0, 0.0, None))
        points = np.stack([x * factor, y * factor, sign * (1.0 - rho2 / 2.0)], axis=-1)
        flat = points[inside]
        settled = settled_pose(gauss, flat)
        captured = np.zeros(len(flat), bool)
        for pose in range(gauss.m):
            mask = settled == pose
            if mask.any():
                captured[mask] = regions.contains(pose, flat[mask])
        image = np.ones(x.shape + (3,))
        rgb = np.array([colours(int(k) % 10)[:3] for k in settled])
        light = 1.0 - 0.55 * (1.0 - rgb)
        image[inside] = np.where(captured[:, None], rgb * 0.8, light)
        ax.imshow(image, origin='lower', extent=(grid[0], grid[-1], grid[0], grid[-1]))
        for pose in range(gauss.m):
            for arc in regions.boundary(pose):
                line = arc.points(24)
                keep = np.sign(line[:, 2] + 1e-300) == sign
                if keep.sum() >= 2:
                    flat_line = _lambert(line[keep])
                    ax.plot(flat_line[:, 0], flat_line[:, 1], color='k', lw=0.7)
        for pose in gauss.poses:
            if np.sign(pose.normal[2] + 1e-300) == sign:
                px, py = _lambert(pose.normal[None, :])[0]
                ax.plot(px, py, 'o', color='k', ms=4)
                ax.text(px, py, f' {pose.id}', fontsize=8)
        for saddle in gauss.saddles:
            if np.sign(saddle.configuration[2] + 1e-300) == sign and \
                    saddle.poses[0] != saddle.poses[1]:
                px, py = _lambert(saddle.configuration[None, :])[0]
                ax.plot(px, py, 'x', color='0.2', ms=4)
        ax.set_title(f'gravity along {"+" if sign > 0 else "-"}z (part frame), equal-area')
        ax.set_aspect('equal')
        ax.axis('off')
    figure.tight_layout(rect=(0, 0, 1, 0.94))
    figure.suptitle('Basins (light) and capture regions (dark, Eq. 4 arcs) of the stable poses')
    figure.savefig(path, dpi=120)
    plt.close(figure)
