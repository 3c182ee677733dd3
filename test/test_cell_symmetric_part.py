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
A symmetric part in the whole cell (the real nodes as separate processes over DDS).

The part is a square prism (30 x 30 x 12 mm, D4) from a user's own parts directory, its target the
face down at yaw 0. Its two flat faces are one pose class and its yaw repeats every quarter turn,
so a prism dropped on the flipped face is already in the target: one transfer feeds it. On the
cell's pads (too large for its 6 mm axis height on a flat face) no pivot grasp flips it, so without
symmetry such a drop had no plan at all and was recirculated. Six prisms are dropped in two waves,
three on the flipped face at yaws 19 to 31 deg off the nearest quarter turn of the target yaw,
three at random: all are fed, the flipped ones with one grasp each, and the ground truth is the
target modulo the symmetry.
"""

import math
import os
import threading
import time

from geometry_msgs.msg import Point, Pose, Quaternion
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from scipy.spatial.transform import Rotation
import trimesh

from pivot_bringup.cell_launcher import Cell
from pivot_bringup.demo import fed_pose_errors, pose_classes_of
from pivot_bringup.supply import supply_pitch
from pivot_msgs.msg import FeederEvent, PartStateArray, Status
from pivot_msgs.srv import FeederControl, SpawnPart
from pivot_planner.core import load_library_part, read_definition
from pivot_planner.core.gripper import cell_gripper
from pivot_planner.core.orientation import rest_rotation
from pivot_planner.core.transition_graph import UNREACHABLE, plan_lengths
from pivot_planner.planning_service import PartsLibrary, PlannerSettings

from spinning_node import FEEDER_EVENTS_QOS

pytestmark = [pytest.mark.integration, pytest.mark.slow]

WALL_LIMIT = 200.0
TOLERANCE_DEG = 3.0        # tilt off the nearest normal of the target's class
YAW_TOLERANCE_DEG = 5.0    # turn about the vertical off the nearest equivalent target yaw
FLIPPED_YAWS = (0.5, 1.9, -2.6)   # [rad] 29, 19 and 31 deg off the nearest quarter turn


def _prism_library(directory):
    os.makedirs(directory)
    trimesh.creation.box([30.0, 30.0, 12.0]).export(os.path.join(directory, 'prism.stl'))
    definition_file = os.path.join(directory, 'prism.yaml')
    with open(definition_file, 'w') as stream:
        stream.write('mesh: prism.stl\nunits: 0.001\nmu: 0.5\ndensity: 1100.0\n'
                     'default_target_pose: 0\ndefault_target_yaw: 0.0\n')
    return directory, load_library_part(read_definition(definition_file, directory))


def test_a_symmetric_part_is_fed_from_any_equivalent_pose(tmp_path):
    parts_dir, part = _prism_library(str(tmp_path / 'parts'))
    target = part.poses[0]
    flipped = next(p for p in part.poses if p.normal @ target.normal < -0.99)
    classes = pose_classes_of(parts_dir, 'prism')
    assert classes.class_of[flipped.id] == classes.class_of[target.id]
    # Without the symmetry the flipped face has no plan to the target on these pads.
    # No request timeout: on a loaded machine the capturing grasps take longer than 30 s.
    library = PartsLibrary(PlannerSettings(parts_dir, gripper=cell_gripper(),
                                           request_timeout=None))
    raw = plan_lengths(library.planning_matrix('prism', 0.0, allow_capturing=True))
    assert raw[flipped.id, target.id] == UNREACHABLE

    parameters = [f'parts_dir:={parts_dir}']
    log_dir = tmp_path / 'logs'
    cell = Cell('/symmetric', str(log_dir), planner=parameters, sensor=parameters,
                sim=parameters + ['seed:=7'], executor=parameters)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('symmetric_test', namespace='/symmetric', context=context)
    events, truth = [], {}
    lock = threading.Lock()

    def on_truth(message):
        with lock:
            for state in message.parts:
                truth[state.instance_id] = state

    node.create_subscription(FeederEvent, 'feeder_events', events.append, FEEDER_EVENTS_QOS)
    node.create_subscription(PartStateArray, 'part_states', on_truth, 10)
    spinner_executor = SingleThreadedExecutor(context=context)
    spinner_executor.add_node(node)
    spinner = threading.Thread(target=spinner_executor.spin, daemon=True)
    spinner.start()
    try:
        spawn = node.create_client(SpawnPart, 'spawn_part')
        control = node.create_client(FeederControl, 'feeder_control')
        for client in (spawn, control):
            assert client.wait_for_service(timeout_sec=90)
        spacing = supply_pitch(part) + 0.01
        flipped_ids, spawned = [], []
        deadline = time.monotonic() + WALL_LIMIT
        # Two waves of three along the belt (six at once would reach beyond its end).
        for wave in range(2):
            for k in range(3):
                position = Point(x=0.15 - spacing * k, y=0.0)
                if (wave + k) % 2 == 0 and len(flipped_ids) < len(FLIPPED_YAWS):
                    x, y, z, w = Rotation.from_matrix(rest_rotation(
                        flipped.normal, FLIPPED_YAWS[len(flipped_ids)])).as_quat()
                    request = SpawnPart.Request(part_type='prism', pose=Pose(
                        position=position, orientation=Quaternion(x=x, y=y, z=z, w=w)))
                else:
                    request = SpawnPart.Request(part_type='prism', pose=Pose(
                        position=position), random_orientation=True)
                response = spawn.call(request, timeout_sec=30)
                assert response.status.code == Status.SUCCESS, response.status.message
                spawned.append(response.instance_id)
                if not request.random_orientation:
                    flipped_ids.append(response.instance_id)
            if wave == 0:
                assert control.call(FeederControl.Request(
                    command=FeederControl.Request.START), timeout_sec=30).feeding
            while len({e.instance_id for e in events}) < len(spawned) and \
                    time.monotonic() < deadline:
                time.sleep(0.5)
        assert len(flipped_ids) == len(FLIPPED_YAWS)
        assert sorted(e.instance_id for e in events) == sorted(spawned)
        assert all(e.outcome == FeederEvent.FED for e in events), \
            [(e.instance_id, e.reason.message) for e in events]
        by_id = {e.instance_id: e for e in events}
        # The flipped ones: one transfer each (no pivot grasp; without symmetry no plan).
        assert [by_id[i].grasps for i in flipped_ids] == [1, 1, 1], \
            [(i, by_id[i].grasps, by_id[i].final_pose_id) for i in flipped_ids]
        assert all(classes.class_of[e.final_pose_id] == classes.class_of[target.id]
                   for e in events)
        with lock:
            final = dict(truth)
        errors = fed_pose_errors(parts_dir, events, final)
        assert sorted(errors) == sorted(spawned)
        for instance_id, error in errors.items():
            assert error.tilt < TOLERANCE_DEG and error.yaw < YAW_TOLERANCE_DEG, \
                (instance_id, error)
        # Independently of the group: the fed parts' corners lie where the target's would,
        # up to a quarter turn or a flip (the prism's own corners, as a point set).
        corners = np.asarray(part.model.vertices) - np.asarray(part.model.com)
        goal = corners @ rest_rotation(target.normal, 0.0).T
        for instance_id in spawned:
            o = final[instance_id].pose.orientation
            placed = corners @ Rotation.from_quat([o.x, o.y, o.z, o.w]).as_matrix().T
            gaps = np.linalg.norm(placed[:, None, :] - goal[None, :, :], axis=2).min(axis=1)
            reach = float(np.linalg.norm(corners, axis=1).max())
            assert gaps.max() < reach * math.radians(TOLERANCE_DEG + YAW_TOLERANCE_DEG), \
                (instance_id, gaps.max())
    finally:
        spinner_executor.shutdown()
        spinner.join(timeout=10)
        node.destroy_node()
        rclpy.shutdown(context=context)
        cell.close()
