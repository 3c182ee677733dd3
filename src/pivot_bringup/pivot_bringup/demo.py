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
pivot-feeder-demo: the whole simulated cell feeding a stream of parts, with a report.

Starts the planner, pose sensor, workcell sim and executor as separate processes, drops parts
at random orientations onto the belt upstream of the pick zone (a singulated stream: supply),
and waits until every part has its one outcome. Prints the report,
writes a timeline figure, with --video a GIF of the cell, and with --record an MCAP file of
the cell's topics (recorder). Exits 1 if a part is unaccounted for.
"""

import argparse
from collections import Counter, deque
import os
import sys
import threading
import time
from typing import NamedTuple

from geometry_msgs.msg import Point, Pose
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

from pivot_executor.feeding import FEEDER_EVENTS_KEPT
from pivot_msgs.msg import FeederEvent, PartStateArray
from pivot_msgs.srv import (FeederControl, GetStatistics, ListParts, LoadPart, SetTargetPose,
                            SpawnPart)

from pivot_planner.core import (PivotPlannerError, check_library_dir, load_library_part,
                                read_definition)
from pivot_planner.core.orientation import quaternion_to_matrix
from pivot_planner.core.symmetric_target import check_target
from pivot_planner.core.symmetry import part_symmetry, pose_classes
from pivot_planner.ros_support import default_parts_dir, latched_qos

from .cell_launcher import Cell, cell_pads
from .recorder import CellRecorder
from .supply import DROP_X, drop_zone_clear, LockstepSupply, QUEUE

# Topics the recording must have before feeding starts (relative to the cell's namespace).
RECORDED_BEFORE_START = ('feeder_events', 'executor_state', 'part_states', 'joint_states',
                         'clock')

DEMO_NODE = 'pivot_feeder_demo'
# Ground-truth states kept per part (part_states at 50 Hz: 4 s) to find the one at an event.
TRUTH_KEPT = 200


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


OUTCOMES = {FeederEvent.FED: 'fed', FeederEvent.RECIRCULATED: 'recirculated',
            FeederEvent.FAILED: 'failed'}


def _parser():
    parser = argparse.ArgumentParser(prog='pivot-feeder-demo',
                                     description=__doc__.strip().split('\n')[0])
    parser.add_argument('--parts', type=int, default=20, help='parts to feed')
    parser.add_argument('--prepare-timeout', type=float, default=120.0,
                        help='wall-clock limit [s] for the planner to prepare the part type '
                             '(capturing grasps of a tessellated round part take minutes)')
    parser.add_argument('--part-type', default='notched_block',
                        help='part type: a definition (PART.yaml) of the parts library')
    parser.add_argument('--parts-dir', default=None,
                        help='parts library of every node: part definition YAMLs and their '
                             'meshes (default: the installed samples)')
    parser.add_argument('--target', type=int, default=None,
                        help='target stable pose (default: the part definition\'s)')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--out', default='out', help='directory for the report and figures')
    parser.add_argument('--video', action='store_true', help='also write out/demo.gif')
    parser.add_argument('--record', default=None, metavar='FILE.mcap',
                        help="record the cell's topics and /diagnostics into this MCAP file "
                             "(Foxglove, ros2 bag)")
    parser.add_argument('--timeout', type=float, default=1200.0, help='wall-clock limit [s]')
    parser.add_argument('--namespace', default='/demo')
    parser.add_argument('--slip-grasps', default='',
                        help='fault injection: comma-separated gripper closes (from 1) that slip')
    parser.add_argument('--drop-rate', type=float, default=0.0,
                        help="fault injection: the pose sensor's detection drop rate [0..1]")
    parser.add_argument('--lockstep', action='store_true',
                        help='run the sim in lockstep with the camera, the executor and the '
                             'supply (a seed reproduces the run; slower than free running)')
    return parser


class FedPoseError(NamedTuple):
    """How far a fed part's ground truth is from its target [deg], modulo its symmetry."""

    tilt: float   # between the down direction and the nearest normal of the target's class
    yaw: float    # of the turn about the vertical from the nearest equivalent yaw, in [0, 180]


def fed_pose_errors_of(group, poses, rotation, target_pose, target_yaw):
    """
    Return (tilt, yaw) [deg] of ``rotation`` (world <- part) from the target (pose, yaw).

    The least over the part's symmetry ``group``: from the pose of the target's class it rests
    nearest, at the nearest of the target's equivalent yaws there.
    """
    check = check_target(group, poses, rotation, target_pose, target_yaw, 0.0, 0.0)
    return float(np.degrees(check.tilt)), float(np.degrees(abs(check.yaw_error)))


def pose_classes_of(parts_dir, part_type):
    """
    Return the stable poses of a library part type grouped by its symmetry (PoseClasses).

    A fed part's final pose id may be any of its target's class.
    """
    part = load_library_part(read_definition(os.path.join(parts_dir, f'{part_type}.yaml'),
                                             parts_dir))
    return pose_classes(part_symmetry(part.model), part.poses)


def fed_pose_errors(parts_dir, events, truth, target_yaws=None):
    """
    Compare each fed part's ground truth with its target pose and yaw, modulo its symmetry.

    Return {instance: FedPoseError}.

    ``truth`` maps instance ids to their PartState at their outcome (as DemoRun keeps it);
    ``target_yaws`` maps part types to the target yaw [rad] they were fed to (default: each
    part definition's).
    """
    target_yaws = dict(target_yaws or {})
    parts = {}
    errors = {}
    for event in events:
        if event.outcome != FeederEvent.FED or event.instance_id not in truth:
            continue
        if event.part_type not in parts:
            definition = read_definition(os.path.join(parts_dir, f'{event.part_type}.yaml'),
                                         parts_dir)
            part = load_library_part(definition)
            parts[event.part_type] = (part.poses, part_symmetry(part.model))
            target_yaws.setdefault(event.part_type, definition.default_target_yaw)
        poses, group = parts[event.part_type]
        o = truth[event.instance_id].pose.orientation
        rotation = quaternion_to_matrix([o.x, o.y, o.z, o.w])
        errors[event.instance_id] = FedPoseError(*fed_pose_errors_of(
            group, poses, rotation, event.target_pose_id, target_yaws[event.part_type]))
    return errors


def load_demo_part(parts_dir, part_type):
    """
    Return the LibraryPart the demo feeds.

    Raise PivotPlannerError naming an unknown part type (and the library's types) or the part's
    load error.
    """
    part_types = check_library_dir(parts_dir)
    if part_type not in part_types:
        raise PivotPlannerError(f'unknown part type {part_type!r}; the parts library '
                                f'{parts_dir!r} has {", ".join(part_types)}')
    return load_library_part(read_definition(os.path.join(parts_dir, f'{part_type}.yaml'),
                                             parts_dir))


class DemoRun:
    def __init__(self, args, part=None):
        self.args = args
        self.parts_dir = parts_dir_of(args)
        self.part = part if part is not None else load_demo_part(self.parts_dir, args.part_type)
        # The demo sets a --target pose at the definition's yaw.
        self.target_yaw = self.part.definition.default_target_yaw
        os.makedirs(args.out, exist_ok=True)
        sim = [f'seed:={args.seed}']
        if getattr(args, 'real_time_factor', 0.0) > 0.0:
            sim.append(f'real_time_factor:={args.real_time_factor}')
        slips = getattr(args, 'slip_grasps', '')
        if slips:
            sim.append(f'slip_grasps:=[{slips}]')
        sensor = [f'seed:={args.seed}']
        if getattr(args, 'drop_rate', 0.0) > 0.0:
            sensor.append(f'miss_probability:={args.drop_rate}')
        if args.video:
            sim += [f'record_dir:={os.path.abspath(os.path.join(args.out, "demo_frames"))}',
                    'record_period:=0.25']
        # One tool change for the run: the pads that feed this part type best.
        self.pads = cell_pads(args.part_type, self.parts_dir)
        print(f'{args.part_type}: {self.pads.describe()}', flush=True)
        # Free running, as a workcell runs; in lockstep (the integration tests) the world also
        # waits for this node's supply, so that a seed reproduces the run (supply).
        self.lockstep = bool(getattr(args, 'lockstep', False))
        if self.lockstep:
            cell = args.namespace.rstrip('/')
            sim.append(f'lockstep_wait_for:=[{cell}/pose_sensor,{cell}/executor,'
                       f'{cell}/{DEMO_NODE}]')
        self.cell = Cell(args.namespace, os.path.join(args.out, 'demo_logs'), sim=sim,
                         sensor=sensor, pads=self.pads.pad, parts_dir=self.parts_dir,
                         lockstep=self.lockstep)
        rclpy.init()
        self.node = rclpy.create_node(DEMO_NODE, namespace=args.namespace)
        self.lock = threading.Lock()
        self.events = {}
        self.spawned = {}
        self.sim_time = 0.0
        self.truth = {}       # instance id -> PartState: at its outcome event, or the latest
        self._recent = {}     # instance id -> deque of (stamp [s], PartState): see _on_event
        self.event_log = []   # every event received, duplicates included
        # Transient-local as the executor publishes them: the outcomes of parts that ended
        # before this subscription matched arrive too.
        self.node.create_subscription(FeederEvent, 'feeder_events', self._on_event,
                                      latched_qos(FEEDER_EVENTS_KEPT))
        self.node.create_subscription(PartStateArray, 'part_states', self._on_truth, 10)
        self.node.create_subscription(Clock, self.cell.clock_topic, self._on_clock, 10)
        self.supply = LockstepSupply(self.node, args.part_type, self.part, args.parts,
                                     self._on_spawned) if self.lockstep else None
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.recorder = CellRecorder(self.node, args.record, args.namespace) \
            if getattr(args, 'record', None) else None
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _on_event(self, event):
        with self.lock:
            self.event_log.append(event)
            if event.instance_id in self.events:
                self.node.get_logger().error(f'second event for part {event.instance_id}')
                return
            self.events[event.instance_id] = (self.sim_time, event)
            # States taken before this event but stamped after it (the topics are not ordered
            # with each other): the truth is the last state stamped at or before the event.
            at = _seconds(event.header.stamp)
            before = [state for stamp, state in self._recent.get(event.instance_id, ())
                      if stamp <= at]
            if before:
                self.truth[event.instance_id] = before[-1]

    def _on_truth(self, message):
        # A part's ground truth is kept as it was at its outcome event (by the stamps): a fed
        # part is judged where it was when the executor declared it fed (assembly takes it
        # then), not after a later part's set-down may have nudged it before the sim took it
        # out, nor where it hung in the jaws if this node takes the states late.
        stamp = _seconds(message.header.stamp)
        with self.lock:
            for state in message.parts:
                recent = self._recent.setdefault(state.instance_id, deque(maxlen=TRUTH_KEPT))
                recent.append((stamp, state))
                ended = self.events.get(state.instance_id)
                if ended is None or stamp <= _seconds(ended[1].header.stamp):
                    self.truth[state.instance_id] = state
            present = {state.instance_id for state in message.parts}
            for instance_id in [i for i in self._recent if i not in present and
                                i in self.events]:
                del self._recent[instance_id]     # out of the world and ended

    def _on_spawned(self, instance_id):
        with self.lock:
            self.spawned[instance_id] = self.sim_time

    def _on_clock(self, message):
        with self.lock:
            self.sim_time = _seconds(message.clock)

    def _drop_zone_clear(self, open_parts):
        with self.lock:
            states = [self.truth.get(i) for i in open_parts]
        if any(state is None for state in states):
            return False
        return drop_zone_clear(self.part, (state.pose for state in states))

    def _client(self, kind, name):
        client = self.node.create_client(kind, name)
        if not client.wait_for_service(timeout_sec=120.0):
            raise RuntimeError(f'{name} is not available')
        return client

    def _wait_for_planner(self, part_type, timeout=120.0):
        """
        Start feeding once the planner has prepared the part type (its warm-up).

        As a line starts once its cell is up; the first part would otherwise wait seconds.
        """
        parts = self._client(ListParts, 'list_parts')
        # A request naming the part type moves it to the front of the planner's preparation
        # (pivot_planner.readiness): the cell is ready for the part it feeds first, however
        # many part types the library holds. Its answer is not needed.
        self._client(LoadPart, 'load_part').call_async(LoadPart.Request(part_id=part_type))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            response = parts.call(ListParts.Request())
            if any(p.part_id == part_type and (p.prepared or p.status.code != 0)
                   for p in response.parts):
                return
            time.sleep(0.2)
        raise RuntimeError(f'the planner did not prepare {part_type!r} in {timeout:.0f} s')

    def run(self):
        args = self.args
        spawn = self._client(SpawnPart, 'spawn_part')
        control = self._client(FeederControl, 'feeder_control')
        if args.target is not None:
            self._client(SetTargetPose, 'set_target_pose').call(SetTargetPose.Request(
                part_type=args.part_type, target_pose_id=args.target,
                target_yaw=self.target_yaw))
        self._wait_for_planner(args.part_type, getattr(args, 'prepare_timeout', 120.0))
        if self.recorder is not None:
            self.recorder.wait_for([f'{args.namespace.rstrip("/")}/{topic}'
                                    for topic in RECORDED_BEFORE_START], timeout=60.0)
        control.call(FeederControl.Request(command=FeederControl.Request.START))
        if self.supply is not None and not self.supply.start():
            raise RuntimeError('spawn_part is not available')
        begin = time.monotonic()
        while time.monotonic() - begin < args.timeout:
            dead = [role for role, process in self.cell.processes.items()
                    if process.poll() is not None]
            if dead:
                raise RuntimeError(f'cell process {dead} exited; see '
                                   f'{os.path.join(args.out, "demo_logs")}')
            with self.lock:
                open_parts = [i for i in self.spawned if i not in self.events]
                done = len(self.spawned) >= args.parts and not open_parts
            if done:
                break
            if self.supply is None and len(self.spawned) < args.parts and \
                    len(open_parts) < QUEUE and self._drop_zone_clear(open_parts):
                response = spawn.call(SpawnPart.Request(
                    part_type=args.part_type, pose=Pose(position=Point(x=DROP_X, y=0.0)),
                    random_orientation=True))
                if response.status.code == 0:
                    with self.lock:
                        self.spawned[response.instance_id] = self.sim_time
            # Short: the sim runs several times faster than the wall clock.
            time.sleep(0.05)
        statistics = self._client(GetStatistics, 'get_statistics').call(
            GetStatistics.Request()).statistics
        if self.recorder is not None:
            self.recorder.close()   # the report states what the file holds
        return statistics, time.monotonic() - begin

    def report(self, statistics, wall):
        with self.lock:
            events = dict(self.events)
            spawned = dict(self.spawned)
        outcomes = Counter(OUTCOMES[e.outcome] for _, e in events.values())
        reasons = Counter(e.reason.message for _, e in events.values()
                          if e.outcome != FeederEvent.FED)
        missing = sorted(set(spawned) - set(events))
        fed = [e for _, e in events.values() if e.outcome == FeederEvent.FED]
        span = (max((t for t, _ in events.values()), default=0.0)
                - min(spawned.values(), default=0.0))
        lines = [
            f'parts: {len(spawned)} dropped on the belt ({self.args.part_type}), '
            f'{outcomes["fed"]} fed into the target pose, {outcomes["recirculated"]} '
            f'recirculated, {outcomes["failed"]} failed, {len(missing)} unaccounted',
            f'gripper: {self.pads.describe()}',
            'grasps per part: '
            f'{sum(e.grasps for _, e in events.values()) / max(1, len(events)):.2f}'
            f' (fed parts: {sum(e.grasps for e in fed) / max(1, len(fed)):.2f})',
            f'throughput: {outcomes["fed"] / max(span / 60.0, 1e-9):.1f} parts per minute of sim '
            f'time ({span:.0f} s of sim time, {wall:.0f} s of wall time, real-time factor '
            f'{span / max(wall, 1e-9):.1f})',
        ]
        for reason, count in reasons.most_common():
            lines.append(f'  not fed ({count}): {reason}')
        with self.lock:
            truth = dict(self.truth)
        errors = fed_pose_errors(self.parts_dir, [e for _, e in events.values()], truth,
                                 {self.args.part_type: self.target_yaw})
        if errors:
            tilts = [error.tilt for error in errors.values()]
            yaws = [error.yaw for error in errors.values()]
            lines.append(f'ground truth: {sum(a < 3.0 for a in tilts)} of '
                         f'{len(errors)} fed parts rest on the target pose within 3 deg '
                         f'(worst {max(tilts):.2f} deg), {sum(a < 5.0 for a in yaws)} at the '
                         f'target yaw within 5 deg (worst {max(yaws):.2f} deg)')
        if self.recorder is not None:
            counts = {topic: n for topic, n in self.recorder.counts.items() if n}
            lines.append(f'recording: {self.args.record} ({sum(counts.values())} messages on '
                         f'{len(counts)} topics)')
        if missing:
            lines.append(f'  UNACCOUNTED: {missing}')
        text = '\n'.join(lines)
        print(text)
        with open(os.path.join(self.args.out, 'demo_report.txt'), 'w', encoding='utf-8') as out:
            out.write(text + '\n')
        self._figure(spawned, events)
        return 1 if missing else 0

    def _figure(self, spawned, events):
        import matplotlib
        matplotlib.use('Agg')
        from matplotlib import pyplot
        colours = {'fed': 'tab:green', 'recirculated': 'tab:orange', 'failed': 'tab:red'}
        fig, ax = pyplot.subplots(figsize=(9, 0.3 * len(spawned) + 1.5))
        for row, (instance, start) in enumerate(sorted(spawned.items())):
            end, event = events.get(instance, (start, None))
            outcome = OUTCOMES[event.outcome] if event is not None else 'failed'
            ax.barh(row, max(end - start, 0.1), left=start, color=colours[outcome])
            if event is not None:
                ax.text(end + 0.5, row, f'{event.grasps} grasps', va='center', fontsize=7)
        ax.set_yticks(range(len(spawned)))
        ax.set_yticklabels([f'part {i}' for i in sorted(spawned)], fontsize=7)
        ax.set_xlabel('sim time [s]: dropped on the belt -> outcome')
        handles = [matplotlib.patches.Patch(color=c, label=k) for k, c in colours.items()]
        ax.legend(handles=handles, loc='lower right', fontsize=8)
        ax.set_title(f'{self.args.part_type}: per-part timeline')
        fig.tight_layout()
        fig.savefig(os.path.join(self.args.out, 'demo_timeline.png'), dpi=110)
        pyplot.close(fig)

    def video(self):
        frames_dir = os.path.join(self.args.out, 'demo_frames')
        if not os.path.isdir(frames_dir):
            return
        from PIL import Image
        names = sorted(n for n in os.listdir(frames_dir) if n.endswith('.png'))
        frames = [Image.open(os.path.join(frames_dir, n)).convert('P') for n in names]
        if frames:
            frames[0].save(os.path.join(self.args.out, 'demo.gif'), save_all=True,
                           append_images=frames[1:], duration=80, loop=0)
            print(f'video: {os.path.join(self.args.out, "demo.gif")} ({len(frames)} frames)')

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=10)
        if self.recorder is not None:
            self.recorder.close()
        self.node.destroy_node()
        rclpy.try_shutdown()
        self.cell.close()


def run_stream(args):
    """
    Run a DemoRun of ``args`` (the demo's options) to its end, then close its cell.

    Return (spawned {instance id: sim time dropped}, every FeederEvent received in order,
    ground truth {instance id: PartState at its outcome}, the executor's FeederStatistics).
    """
    demo = DemoRun(args)
    try:
        statistics, _ = demo.run()
        with demo.lock:
            return dict(demo.spawned), list(demo.event_log), dict(demo.truth), statistics
    finally:
        demo.close()


def parts_dir_of(args):
    """Return the demo's parts library: --parts-dir, else the installed samples."""
    return os.path.abspath(args.parts_dir) if getattr(args, 'parts_dir', None) \
        else default_parts_dir()


def main(argv=None):
    """Console entry point: a bad part type or parts library is one line and exit code 2."""
    args = _parser().parse_args(argv)
    try:
        part = load_demo_part(parts_dir_of(args), args.part_type)
        if args.target is not None and not 0 <= args.target < len(part.poses):
            raise PivotPlannerError(f'--target {args.target}: {args.part_type!r} has '
                                    f'{len(part.poses)} stable poses (0..{len(part.poses) - 1})')
        if args.record is not None and not args.record.endswith('.mcap'):
            raise PivotPlannerError(f'--record {args.record!r}: the file name must end with '
                                    f'.mcap')
    except PivotPlannerError as error:
        print(f'pivot-feeder-demo: error: {error}', file=sys.stderr)
        return 2
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    demo = DemoRun(args, part)
    try:
        statistics, wall = demo.run()
        code = demo.report(statistics, wall)
        if args.video:
            demo.video()
        return code
    finally:
        demo.close()


if __name__ == '__main__':
    sys.exit(main())
