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
Record a cell's topics into an MCAP file that Foxglove and `ros2 bag` read.

Messages are taken serialized (CDR, `raw=True` subscriptions) and written unchanged, each
channel with the `ros2msg` schema that rosbag2's MCAP storage writes: the type's .msg text
followed by the text of every message type it uses, each after a line of 80 '=' and
`MSG: pkg/msg/Type`. The recorded topics are every topic of the cell's namespace (whatever
its type: the arm's command topic included, whatever the executor drives) and /diagnostics;
hidden topics (a name part starting with '_', e.g. an action's internals) are left out, as
`ros2 bag record` leaves them out.
"""

import importlib
import os
import re
import threading
import time

from ament_index_python.packages import get_package_share_directory
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['MsgdefError', 'message_definition', 'recorded_topic', 'CellRecorder']

DISCOVERY_PERIOD = 0.5   # [s] how often the graph is checked for new topics
GLOBAL_TOPICS = ('/diagnostics',)
_DELIMITER = '=' * 80
_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
               'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


class MsgdefError(ValueError):
    """A message type whose .msg definition (or one it uses) is not installed."""


def _msg_text(full_type):
    """Return the installed .msg text of 'pkg/msg/Type'."""
    package, _, name = full_type.split('/')
    try:
        path = os.path.join(get_package_share_directory(package), 'msg', f'{name}.msg')
    except LookupError as error:
        raise MsgdefError(f'{full_type}: package {package!r} is not installed') from error
    try:
        with open(path, encoding='utf-8') as stream:
            return stream.read()
    except OSError as error:
        raise MsgdefError(f'{full_type}: no message definition {path}') from error


def _field_types(text, package):
    """Return the non-primitive field types ('pkg/msg/Type') of a .msg text, in order."""
    types = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        field_type = re.sub(r'\[[^\]]*\]$', '', line.split()[0])   # an array's brackets
        field_type = re.sub(r'<=\d+$', '', field_type)             # a bounded string's bound
        if field_type in _PRIMITIVES:
            continue
        if '/' in field_type:
            dep_package, _, name = field_type.rpartition('/')
            dep_package = dep_package.split('/')[0]
        else:
            dep_package, name = package, field_type
        types.append(f'{dep_package}/msg/{name}')
    return types


def message_definition(full_type):
    """
    Return the `ros2msg` schema text of 'pkg/msg/Type' (as rosbag2 writes it).

    The type's .msg text, then each type it uses (depth first, each once) after its delimiter.
    """
    main = _msg_text(full_type)
    parts = [main.rstrip('\n')]
    seen = {full_type}
    pending = list(reversed(_field_types(main, full_type.split('/')[0])))
    while pending:
        dependency = pending.pop()
        if dependency in seen:
            continue
        seen.add(dependency)
        text = _msg_text(dependency)
        parts.append(f'{_DELIMITER}\nMSG: {dependency}\n{text.rstrip(chr(10))}')
        pending.extend(reversed(_field_types(text, dependency.split('/')[0])))
    return '\n'.join(parts) + '\n'


def recorded_topic(name, namespace):
    """
    Tell whether topic ``name`` is one of the cell's recorded topics.

    Recorded topics are in ``namespace`` (or global, GLOBAL_TOPICS) and not hidden.
    """
    if name in GLOBAL_TOPICS:
        return True
    prefix = namespace.rstrip('/') + '/'
    if not name.startswith(prefix) or name.endswith('/parameter_events') or \
            name.endswith('/rosout'):
        return False
    return not any(part.startswith('_') for part in name[len(prefix):].split('/'))


class CellRecorder:
    """
    Record the cell's topics to an MCAP file.

    Subscribes (serialized) to the cell's topics of ``node``'s graph as they appear and writes
    every message to the MCAP file ``path``; ``close()`` finishes the file.

    ``counts`` holds the messages written per topic. The node must be spun by an executor
    (one thread: the callbacks and the discovery timer write the file).
    """

    def __init__(self, node, path, namespace):
        self._node = node
        self._namespace = '/' + namespace.strip('/') if namespace.strip('/') else ''
        directory = os.path.dirname(os.path.abspath(path))
        os.makedirs(directory, exist_ok=True)
        self._stream = open(path, 'wb')
        self._writer = Writer(self._stream, compression=CompressionType.ZSTD)
        self._writer.start(profile=Profile.ROS2, library='pivot_bringup recorder')
        self._lock = threading.Lock()
        self._schemas = {}     # type -> schema id
        self._channels = {}    # topic -> channel id
        self._subscriptions = []
        self._skipped = set()
        self.counts = {}
        self._closed = False
        self._timer = node.create_timer(DISCOVERY_PERIOD, self._discover)
        self._discover()

    @property
    def topics(self):
        """Return the topics subscribed so far."""
        with self._lock:
            return set(self._channels)

    def wait_for(self, topics, timeout):
        """
        Block until every topic in ``topics`` (absolute names) is subscribed.

        Raise TimeoutError naming the missing ones.
        """
        deadline = time.monotonic() + timeout
        while True:
            missing = set(topics) - self.topics
            if not missing:
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f'the recorder found no publisher of {sorted(missing)} '
                                   f'in {timeout:.0f} s')
            time.sleep(0.1)

    def _discover(self):
        """Subscribe to the recorded topics that have appeared since the last look."""
        try:
            for name, types in self._node.get_topic_names_and_types():
                if name in self._channels or name in self._skipped or \
                        not recorded_topic(name, self._namespace):
                    continue
                self._subscribe(name, types[0])
        except Exception as error:  # a timer callback must not raise
            self._node.get_logger().error(f'recorder: {type(error).__name__}: {error}')

    def _subscribe(self, name, full_type):
        try:
            message_class = _message_class(full_type)
            schema_text = message_definition(full_type)
        except (MsgdefError, ImportError, AttributeError, ValueError) as error:
            self._node.get_logger().warning(f'recorder: {name} not recorded: {error}')
            self._skipped.add(name)
            return
        with self._lock:
            if self._closed:
                return
            if full_type not in self._schemas:
                self._schemas[full_type] = self._writer.register_schema(
                    full_type, SchemaEncoding.ROS2, schema_text.encode())
            channel = self._writer.register_channel(name, MessageEncoding.CDR,
                                                    self._schemas[full_type])
            self._channels[name] = channel
            self.counts[name] = 0
        self._subscriptions.append(self._node.create_subscription(
            message_class, name, lambda data, t=name: self._on_message(t, data),
            self._qos(name), raw=True))

    def _qos(self, name):
        """
        Return the QoS to subscribe with: the publishers' durability and reliability.

        Reliable unless a publisher is best effort; transient local when every publisher is (a
        latched topic's earlier messages arrive too).
        """
        publishers = self._node.get_publishers_info_by_topic(name)
        best_effort = any(p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                          for p in publishers)
        latched = bool(publishers) and all(
            p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
        return QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
                          else ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                          else DurabilityPolicy.VOLATILE)

    def _on_message(self, topic, data):
        """
        Write one serialized message, stamped with the wall-clock receive time.

        As `ros2 bag record` does without --use-sim-time.
        """
        stamp = time.time_ns()
        with self._lock:
            if self._closed:
                return
            self._writer.add_message(self._channels[topic], log_time=stamp, data=bytes(data),
                                     publish_time=stamp, sequence=self.counts[topic])
            self.counts[topic] += 1

    def close(self):
        """Finish the file (the summary and index Foxglove and rosbag2 read)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._timer.cancel()
            self._writer.finish()
            self._stream.close()


def _message_class(full_type):
    """Return the rclpy message class of 'pkg/msg/Type'."""
    package, kind, name = full_type.split('/')
    if kind != 'msg':
        raise ValueError(f'{full_type} is not a message type')
    return getattr(importlib.import_module(f'{package}.msg'), name)
