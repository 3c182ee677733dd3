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
Fault benchmark (not a test): each fault on a 12-part stream through the whole cell.

For every row a fresh four-process cell (cell_launcher.Cell, config/cell.yaml) feeds a
singulated stream of notched blocks, dropped as the demo drops them (upstream of the pick
zone, at most four waiting); once the stream is under way (FAULT_AFTER outcomes) the row's
fault is injected through the cell's public interfaces only (topics, services, parameters,
process signals):

- ``none``: no fault, the baseline;
- ``hostile:<topic>``: for HOSTILE_SECONDS, malformed messages on one input topic of the cell
  (its type read from the ROS graph): every float NaN, +-inf or +-1e300, integers at their
  type's limits or 99, strings empty, unknown or 100 kB, sequences of such elements;
- ``set_parameters``: every writable parameter of every node set to its current value, then
  every float parameter, one at a time, to NaN (a node must refuse it or live with it);
- ``planner_restart``: the planner killed (SIGKILL) and started again 2 s later;
- ``camera_outage``: the pose sensor's miss_probability 1.0 for OUTAGE_SECONDS (no
  detections, the process alive), then 0 again;
- ``sensor_restart``, ``executor_restart``, ``sim_restart``: that process killed (SIGKILL)
  and started again at once (the executor while a part hangs in the jaws, on its ledger file);
- ``world_reset``: the sim's reset_world service.

Each row reports: parts fed, recirculated (with the reasons), unaccounted (a part spawned
with no outcome event, or more than one), crashes (a process of the cell that exited on its
own, with its exit code), the tracebacks in the cell's logs, and the recovery time: wall
seconds from the end of the fault (the burst sent, the process started again, the outage
over) to the next part fed. A row ends when every part has its event, when no outcome has come
for STALL seconds after the fault, or at --row-timeout.

    nohup python bench/bench_faults.py --out out/bench/faults > out/bench/faults/run.log 2>&1 &

prints the table and writes it to <out>/faults.md (with each row's cell logs under <out>/).
"""

import argparse
from collections import Counter
import importlib
import math
import os
import re
import signal
import sys
import threading
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters

from geometry_msgs.msg import Point, Pose
from pivot_bringup.cell_description import node as node_description
from pivot_bringup.cell_launcher import Cell, cell_pads
from pivot_bringup.demo import load_demo_part
from pivot_bringup.supply import DROP_X, part_cog, QUEUE, supply_pitch
from pivot_msgs.msg import ExecutorState, FeederEvent, PartStateArray, Status
from pivot_msgs.srv import FeederControl, ListParts, ResetWorld, SpawnPart
from pivot_planner.ros_support import default_parts_dir

PART_TYPE = 'notched_block'
PARTS = 12
FAULT_AFTER = 3           # outcomes before the fault: the stream is under way
HOSTILE_SECONDS = 3.0     # [s of wall time] of malformed messages, one every HOSTILE_PERIOD
HOSTILE_PERIOD = 0.02
OUTAGE_SECONDS = 5.0      # [s of wall time] without detections
STALL = 120.0             # [s of wall time] with no outcome after the fault: the row ends
SETTLE = 5.0              # [s] after the last outcome: a second event would arrive by then
HOSTILE_TOPICS = ('part_detections', 'motion_status', 'joint_states', 'removed_parts',
                  'arm_controller/joint_trajectory', 'gripper_command', 'belt_speed',
                  'part_states')
# The executor holds a part in the jaws in these phases (executor_restart waits for one).
HOLDING = (ExecutorState.PIVOT, ExecutorState.ROTATE, ExecutorState.PLACE)

FLOATS = (math.nan, math.inf, -math.inf, 1e300, -1e300)
FLOATS32 = (math.nan, math.inf, -math.inf, 3e38, -3e38)
INT_BITS = {'int8': 8, 'int16': 16, 'int32': 32, 'int64': 64,
            'uint8': 8, 'uint16': 16, 'uint32': 32, 'uint64': 64, 'byte': 8, 'char': 8}


def get_message(type_name):
    """
    Return the message class of 'pkg/msg/Name' or 'pkg/Name'.

    (rosidl_runtime_py's, which the wheels lack.)
    """
    parts = type_name.split('/')
    return getattr(importlib.import_module(f'{parts[0]}.msg'), parts[-1])


def hostile_value(type_name, rng):
    """
    Return a malformed value of the rosidl field type ``type_name``.

    ``type_name`` as rosidl spells it: 'double', 'uint32', 'string<=8',
    'sequence<pivot_msgs/PartDetection>', 'double[9]', 'geometry_msgs/Pose'.
    """
    match = re.fullmatch(r'sequence<(.+?)(?:, (\d+))?>', type_name)
    if match:
        count = int(rng.integers(1, 4)) if match.group(2) is None else int(match.group(2))
        return [hostile_value(match.group(1), rng) for _ in range(count)]
    match = re.fullmatch(r'(.+)\[(\d+)\]', type_name)
    if match:
        return [hostile_value(match.group(1), rng) for _ in range(int(match.group(2)))]
    if type_name in ('double', 'float64', 'long double'):
        return float(rng.choice(FLOATS))
    if type_name in ('float', 'float32'):
        return float(rng.choice(FLOATS32))
    if type_name == 'boolean':
        return bool(rng.integers(0, 2))
    if type_name == 'octet':
        return bytes([255])
    if type_name in INT_BITS:
        bits = INT_BITS[type_name]
        if type_name.startswith('u') or type_name in ('byte', 'char'):
            low, high = 0, 2 ** bits - 1
        else:
            low, high = -2 ** (bits - 1), 2 ** (bits - 1) - 1
        value = int(rng.choice([low, high, 99, -1]))
        return min(max(value, low), high)
    match = re.fullmatch(r'w?string(?:<=(\d+))?', type_name)
    if match:
        if match.group(1) is not None:
            return 'x' * int(match.group(1))
        return str(rng.choice(['', 'no_such_part', PART_TYPE, 'x' * 100000],
                              p=[0.3, 0.3, 0.3, 0.1]))
    return hostile_message(get_message(type_name), rng)


def hostile_message(kind, rng):
    """Build a ``kind`` message with every field malformed (hostile_value)."""
    message = kind()
    for name, type_name in message.get_fields_and_field_types().items():
        setattr(message, name, hostile_value(type_name, rng))
    return message


class Row:
    """One fault's run: the cell, the stream of parts, the events, the fault's timing."""

    def __init__(self, fault, out_dir, seed):
        self.fault = fault
        self.namespace = '/faults'
        self.log_dir = os.path.join(out_dir, fault.replace(':', '_'))
        self.parts_dir = default_parts_dir()
        self.part = load_demo_part(self.parts_dir, PART_TYPE)
        self.pitch = supply_pitch(self.part)
        self.pads = cell_pads(PART_TYPE, self.parts_dir).pad
        ledger = os.path.abspath(os.path.join(self.log_dir, 'ledger.sqlite'))
        os.makedirs(self.log_dir, exist_ok=True)
        if os.path.exists(ledger):
            os.remove(ledger)
        # The extra parameters of each role, given again when a process is restarted.
        self.extra = {'planner': [], 'sim': [f'seed:={seed}'], 'sensor': [f'seed:={seed}'],
                      'executor': [f'ledger_file:={ledger}']}
        self.cell = Cell(self.namespace, self.log_dir, sim=self.extra['sim'],
                         sensor=self.extra['sensor'], executor=self.extra['executor'],
                         planner=self.extra['planner'], pads=self.pads, lockstep=False)
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('fault_bench', namespace=self.namespace,
                                      context=self.context)
        self.lock = threading.Lock()
        self.events, self.spawned, self.truth, self.phase = [], [], {}, None
        self.spawned_at = 0.0
        self.node.create_subscription(FeederEvent, 'feeder_events', self._on_event, 100)
        self.node.create_subscription(PartStateArray, 'part_states', self._on_truth, 10)
        self.node.create_subscription(ExecutorState, 'executor_state', self._on_phase, 10)
        self.spawn = self.node.create_client(SpawnPart, 'spawn_part')
        self.clients = {}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.spinner = threading.Thread(target=self.executor.spin, daemon=True)
        self.spinner.start()
        self.restarting = set()     # roles the fault has stopped: not a crash
        self.crashes = {}           # role -> exit code
        self.fault_end = None       # [wall s] the fault is over: recovery counts from here
        self.notes = []

    # -- callbacks ---------------------------------------------------------------------------
    def _on_event(self, event):
        with self.lock:
            self.events.append((time.monotonic(), event))

    def _on_truth(self, message):
        with self.lock:   # the parts in the world now (a reset world has none of the old)
            self.truth = {state.instance_id: state for state in message.parts}

    def _on_phase(self, message):
        self.phase = message

    # -- helpers -----------------------------------------------------------------------------
    def call(self, kind, name, request, timeout=10.0):
        """Send ``request`` to the service ``name``; return the response, or None if unanswered."""
        if name not in self.clients:
            self.clients[name] = self.node.create_client(kind, name)
        client = self.clients[name]
        if not client.wait_for_service(timeout_sec=timeout):
            return None
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        if future.done():
            return future.result()
        client.remove_pending_request(future)
        return None

    def closed(self):
        with self.lock:
            return {event.instance_id for _, event in self.events}

    def outcomes(self):
        with self.lock:
            return len(self.events)

    def kill(self, role):
        self.restarting.add(role)
        process = self.cell.processes.pop(role)
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=20)

    def restart(self, role):
        # The Cell writes the role's log afresh: the killed process's log is kept beside it.
        log = os.path.join(self.log_dir, f'{role}.log')
        if os.path.exists(log):
            os.replace(log, os.path.join(self.log_dir, f'{role}.killed.log'))
        self.cell.start(role, parameters=self.extra[role])
        self.restarting.discard(role)

    def check_processes(self):
        for role, process in list(self.cell.processes.items()):
            if role not in self.restarting and role not in self.crashes and \
                    process.poll() is not None:
                self.crashes[role] = process.returncode

    def start_feeding(self):
        deadline = time.monotonic() + 180.0
        while time.monotonic() < deadline:   # the planner's warm-up of the part type
            response = self.call(ListParts, 'list_parts', ListParts.Request())
            if response is not None and any(p.part_id == PART_TYPE and p.prepared
                                            for p in response.parts):
                break
            time.sleep(0.5)
        response = self.call(FeederControl, 'feeder_control',
                             FeederControl.Request(command=FeederControl.Request.START), 30.0)
        if response is None or not response.feeding:
            raise RuntimeError(f'feeding did not start: {response}')

    def feed(self):
        """Drop the next part when the drop point is clear (as the demo does)."""
        closed = self.closed()
        open_parts = [i for i in self.spawned if i not in closed]
        if len(self.spawned) >= PARTS or len(open_parts) >= QUEUE:
            return
        with self.lock:
            truth = dict(self.truth)
        if self.spawned and self.spawned[-1] not in closed and self.spawned[-1] not in truth \
                and time.monotonic() - self.spawned_at < 5.0:
            return   # the last part not yet in the world's state
        # Open parts that left the world (a reset, a restarted sim) do not block the drop.
        if any(abs(part_cog(self.part, truth[i].pose)[0] - DROP_X) <= self.pitch
               for i in open_parts if i in truth):
            return
        if not self.spawn.service_is_ready():
            return
        future = self.spawn.call_async(SpawnPart.Request(
            part_type=PART_TYPE, pose=Pose(position=Point(x=DROP_X, y=0.0)),
            random_orientation=True))
        deadline = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        if future.done() and future.result().status.code == Status.SUCCESS:
            self.spawned.append(future.result().instance_id)
            self.spawned_at = time.monotonic()
        elif not future.done():
            self.spawn.remove_pending_request(future)

    def done(self):
        return len(self.spawned) >= PARTS and set(self.spawned) <= self.closed()

    def close(self):
        self.executor.shutdown()
        self.spinner.join(timeout=10)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self.cell.close()

    # -- waiting inside a fault (faults are generators, stepped by the row's loop) ------------
    def wait_until(self, condition):
        while not condition():
            yield

    def wait_seconds(self, seconds):
        end = time.monotonic() + seconds
        yield from self.wait_until(lambda: time.monotonic() >= end)

    def under_way(self):
        yield from self.wait_until(lambda: self.outcomes() >= FAULT_AFTER)


# -- the faults ------------------------------------------------------------------------------
def fault_none(row):
    yield from row.under_way()
    row.fault_end = time.monotonic()


def fault_hostile(topic):
    def inject(row):
        yield from row.under_way()
        name = f'{row.namespace}/{topic}'
        types = dict(row.node.get_topic_names_and_types()).get(name)
        if not types or row.node.count_subscribers(name) == 0:
            row.notes.append(f'skipped: no subscriber to {name}')
            row.fault_end = time.monotonic()
            return
        kind = get_message(types[0])
        publisher = row.node.create_publisher(kind, topic, 10)
        rng = np.random.default_rng(19)
        end, sent = time.monotonic() + HOSTILE_SECONDS, 0
        while time.monotonic() < end:
            publisher.publish(hostile_message(kind, rng))
            sent += 1
            yield from row.wait_seconds(HOSTILE_PERIOD)
        row.notes.append(f'{sent} malformed {types[0]}')
        row.fault_end = time.monotonic()
    return inject


def _parameter_message(name, value):
    if isinstance(value, ParameterValue):
        return Parameter(name=name, value=value)
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                     double_value=value))


def fault_set_parameters(row):
    yield from row.under_way()
    for role in ('planner', 'sim', 'sensor', 'executor'):
        target = f'{row.namespace}/{node_description(role).name}'
        listing = row.call(ListParameters, f'{target}/list_parameters', ListParameters.Request())
        if listing is None:
            row.notes.append(f'{role}: list_parameters unanswered')
            continue
        names = [n for n in listing.result.names if n != 'use_sim_time']
        values = row.call(GetParameters, f'{target}/get_parameters',
                          GetParameters.Request(names=names))
        if values is None:
            row.notes.append(f'{role}: get_parameters unanswered')
            continue
        current = dict(zip(names, values.values))
        result = row.call(SetParameters, f'{target}/set_parameters', SetParameters.Request(
            parameters=[_parameter_message(n, v) for n, v in current.items()]), 30.0)
        if result is None:
            row.notes.append(f'{role}: set_parameters (current values) unanswered')
        accepted_nan = []
        for name, value in current.items():
            if value.type != ParameterType.PARAMETER_DOUBLE:
                continue
            result = row.call(SetParameters, f'{target}/set_parameters',
                              SetParameters.Request(parameters=[_parameter_message(name,
                                                                                   math.nan)]))
            if result is not None and result.results[0].successful:
                accepted_nan.append(name)
            yield
        if accepted_nan:
            row.notes.append(f'{role} accepted NaN for {", ".join(accepted_nan)}')
    row.fault_end = time.monotonic()


def fault_restart(role, when=None, pause=0.0):
    def inject(row):
        yield from row.under_way()
        if when is not None:
            yield from row.wait_until(lambda: when(row))
        row.kill(role)
        yield from row.wait_seconds(pause)
        row.restart(role)
        row.fault_end = time.monotonic()
    return inject


def holding(row):
    return row.phase is not None and row.phase.phase in HOLDING


def fault_camera_outage(row):
    yield from row.under_way()
    target = f'{row.namespace}/{node_description("sensor").name}/set_parameters'
    for probability, what in ((1.0, 'start'), (0.0, 'end')):
        result = row.call(SetParameters, target, SetParameters.Request(parameters=[
            _parameter_message('miss_probability', probability)]))
        if result is None or not result.results[0].successful:
            row.notes.append(f'outage {what} refused: {result}')
        if what == 'start':
            yield from row.wait_seconds(OUTAGE_SECONDS)
    row.fault_end = time.monotonic()


def fault_world_reset(row):
    yield from row.under_way()
    response = row.call(ResetWorld, 'reset_world', ResetWorld.Request(seed=7), 30.0)
    if response is None or response.status.code != Status.SUCCESS:
        row.notes.append(f'reset_world: {response}')
    row.fault_end = time.monotonic()


FAULTS = {'none': fault_none,
          **{f'hostile:{topic}': fault_hostile(topic) for topic in HOSTILE_TOPICS},
          'set_parameters': fault_set_parameters,
          'planner_restart': fault_restart('planner', pause=2.0),
          'camera_outage': fault_camera_outage,
          'sensor_restart': fault_restart('sensor'),
          'executor_restart': fault_restart('executor', when=holding),
          'world_reset': fault_world_reset,
          'sim_restart': fault_restart('sim')}


def log_errors(log_dir):
    """{role: tracebacks and 'a callback failed' lines} in the cell's logs."""
    errors = {}
    for name in sorted(os.listdir(log_dir)):
        if name.endswith('.log'):
            with open(os.path.join(log_dir, name), encoding='utf-8', errors='replace') as log:
                text = log.read()
            count = text.count('Traceback') + text.count('a callback failed')
            if count:
                errors[name[:-4]] = count
    return errors


def run_row(fault, out_dir, seed, timeout):
    row = Row(fault, out_dir, seed)
    begin = time.monotonic()
    result = dict(fault=fault)
    try:
        row.start_feeding()
        injector = FAULTS[fault](row)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not row.done():
            last = max([t for t, _ in row.events] + [row.fault_end or 0.0, begin])
            if injector is None and time.monotonic() - last > STALL:
                row.notes.append(f'stalled: no outcome for {STALL:.0f} s after the fault')
                break
            if injector is not None:
                try:
                    next(injector)
                except StopIteration:
                    injector = None
            row.feed()
            row.check_processes()
            time.sleep(0.02)
        if injector is not None:
            row.notes.append('the fault was never injected (its trigger never came)')
        time.sleep(SETTLE)   # a second event for a part would come by now
        row.check_processes()
    except Exception as error:   # the row is reported, the next one runs
        row.notes.append(f'bench error: {type(error).__name__}: {error}')
    finally:
        with row.lock:
            events = list(row.events)
        errors = log_errors(row.log_dir)   # before the cell is stopped
        row.close()
    per_part = Counter(event.instance_id for _, event in events)
    spawned = set(row.spawned)
    fed = [e for _, e in events if e.outcome == FeederEvent.FED and e.instance_id in spawned]
    recirculated = Counter(e.reason.message for _, e in events
                           if e.outcome != FeederEvent.FED and e.instance_id in spawned)
    recovery = next((t - row.fault_end for t, e in events if row.fault_end is not None and
                     t >= row.fault_end and e.outcome == FeederEvent.FED), None)
    result.update(
        spawned=len(spawned), fed=len(fed), recirculated=sum(recirculated.values()),
        reasons=dict(recirculated),
        unaccounted=sorted(i for i in spawned if per_part[i] != 1),
        phantom=sorted(set(per_part) - spawned), crashes=dict(row.crashes),
        errors=errors, recovery=recovery, notes=row.notes,
        wall=time.monotonic() - begin)
    return result


def table(rows, commit):
    lines = [f'commit {commit}; {PARTS} {PART_TYPE} per row; load average (1 min) at the end '
             f'{os.getloadavg()[0]:.1f} (2 cores)', '',
             '| fault | fed / spawned | recirculated (reasons) | unaccounted | crashes | '
             'tracebacks in logs | recovery [s] | notes |',
             '|---|---:|---|---:|---|---|---:|---|']
    for r in rows:
        reasons = '; '.join(f'{n} x {m}' for m, n in r['reasons'].items())
        unaccounted = len(r['unaccounted'])
        detail = [f'ids {r["unaccounted"]}'] if r['unaccounted'] else []
        if r['spawned'] < PARTS:
            detail.append(f'only {r["spawned"]} spawned (the stream waits for the open ones)')
        if r['phantom']:
            detail.append(f'events for unspawned ids {r["phantom"]}')
        crashes = ', '.join(f'{k} (exit {v})' for k, v in r['crashes'].items()) or '0'
        errors = ', '.join(f'{k} {v}' for k, v in r['errors'].items()) or '0'
        recovery = '-' if r['recovery'] is None else f'{r["recovery"]:.1f}'
        notes = '; '.join(detail + r['notes'])
        lines.append(f'| {r["fault"]} | {r["fed"]} / {r["spawned"]} | {r["recirculated"]}'
                     f'{f" ({reasons})" if reasons else ""} | {unaccounted} | {crashes} | '
                     f'{errors} | {recovery} | {notes} |')
    return '\n'.join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--faults', nargs='+', default=list(FAULTS), choices=list(FAULTS),
                        metavar='FAULT', help=f'rows to run (default all: {", ".join(FAULTS)})')
    parser.add_argument('--out', default='out/bench/faults')
    parser.add_argument('--seed', type=int, default=3)
    parser.add_argument('--row-timeout', type=float, default=400.0,
                        help='wall-clock limit of one row after feeding starts [s]')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if 'ROS_DOMAIN_ID' not in os.environ:
        sys.exit('set ROS_DOMAIN_ID to a domain of your own')
    os.makedirs(args.out, exist_ok=True)
    commit = os.popen('git rev-parse --short HEAD 2>/dev/null').read().strip() or 'unknown'
    rows = []
    for fault in args.faults:
        rows.append(run_row(fault, args.out, args.seed, args.row_timeout))
        print(rows[-1], flush=True)
        with open(os.path.join(args.out, 'faults.md'), 'w', encoding='utf-8') as out:
            out.write(table(rows, commit) + '\n')
    print(table(rows, commit))
    return 1 if any(r['unaccounted'] or r['crashes'] or r['spawned'] < PARTS
                    for r in rows) else 0


if __name__ == '__main__':
    sys.exit(main())
