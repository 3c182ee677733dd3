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
Session isolation for every test directory of the workspace.

Each pytest run takes a DDS domain of its own, so that parallel runs on one machine never see
each other's nodes.

ROS_DOMAIN_ID decides: unset or 0 (the default domain, shared with every ROS process on the
machine) stops the run with an error unless ``--ros-domain-id auto`` asks for a free one;
``auto`` takes the first id in 1..232 whose lock file no other run holds; an id in 1..232 is
used and locked, and a run that finds it held by another stops with an error. The lock is an
exclusive flock on /tmp/pivot_feeder_ros_domain_<id>.lock held until the session ends (the
cell's processes inherit the id through the environment, not the lock).
"""

import fcntl
import os
import sys
import threading

import pytest

DOMAIN_IDS = range(1, 233)     # the ids a run may take (ROS 2 allows 0..232 on Linux)
LOCK_FILE = '/tmp/pivot_feeder_ros_domain_{}.lock'

_held = {}   # the open lock file of this session's domain


def pytest_addoption(parser):
    parser.addoption('--ros-domain-id', default=None,
                     help="DDS domain of this run: 'auto' (a free one in 1..232, as "
                          "scripts/run_tests.sh asks) or an id in 1..232 (default: "
                          "$ROS_DOMAIN_ID, which must then be set and not 0)")


def _lock(domain_id):
    """Take the domain's lock file; the open file, or None if another run holds it."""
    handle = open(LOCK_FILE.format(domain_id), 'a+')
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    handle.seek(0)
    handle.truncate()
    handle.write(f'{os.getpid()}\n')
    handle.flush()
    return handle


def take_domain(requested):
    """
    Return the domain id for ``requested``, locked, and its lock file.

    ``requested`` is 'auto', an id as text, or None/'' for unset; raise pytest.UsageError naming
    the problem.
    """
    if requested in (None, '', '0'):
        raise pytest.UsageError(
            'ROS_DOMAIN_ID is unset or 0, the default DDS domain every ROS process on this '
            'machine shares: the tests would see other runs\' nodes (and they ours). Run '
            '`make test` / scripts/run_tests.sh, pass --ros-domain-id auto, or export '
            'ROS_DOMAIN_ID to an id in 1..232 of your own.')
    if requested == 'auto':
        for domain_id in DOMAIN_IDS:
            handle = _lock(domain_id)
            if handle is not None:
                return domain_id, handle
        raise pytest.UsageError('every ROS domain id in 1..232 is taken by another test run')
    try:
        domain_id = int(requested)
    except ValueError:
        raise pytest.UsageError(f'ROS domain id {requested!r} is neither an integer nor '
                                f"'auto'") from None
    if domain_id not in DOMAIN_IDS:
        raise pytest.UsageError(f'ROS domain id {domain_id} is outside 1..232')
    handle = _lock(domain_id)
    if handle is None:
        raise pytest.UsageError(
            f'ROS domain {domain_id} is in use by another test run (lock '
            f'{LOCK_FILE.format(domain_id)} held); pick another id or --ros-domain-id auto')
    return domain_id, handle


def pytest_configure(config):
    """
    Take the domain before any test module creates a ROS context.

    Each pytest-xdist worker takes a free domain of its own, so that two workers' nodes never
    meet either.
    """
    if 'handle' in _held:
        return
    requested = 'auto' if hasattr(config, 'workerinput') else \
        config.getoption('--ros-domain-id') or os.environ.get('ROS_DOMAIN_ID')
    domain_id, handle = take_domain(None if requested is None else requested.strip())
    _held.update(handle=handle, domain_id=domain_id)
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    # Discovery stays on this machine: other hosts may use the same id.
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def pytest_report_header(config):
    domain_id = _held.get('domain_id')
    return None if domain_id is None else \
        f'ROS_DOMAIN_ID={domain_id} (locked: {LOCK_FILE.format(domain_id)})'


def pytest_sessionfinish(session, exitstatus):
    """Keep the exit status for pytest_unconfigure."""
    _held['exitstatus'] = int(exitstatus)


def pytest_terminal_summary(terminalreporter):
    """Name any thread the tests left running (a spinner a test's teardown did not join)."""
    leftover = [thread for thread in threading.enumerate()
                if thread is not threading.main_thread() and thread.is_alive() and
                # pytest-rerunfailures' own server thread
                not type(getattr(getattr(thread, '_target', None), '__self__', None)
                         ).__module__.startswith('pytest_rerunfailures')]
    for thread in leftover:
        terminalreporter.write_line(
            f'[conftest] thread still running at the end of the session: {thread.name} '
            f'({getattr(thread, "_target", None)!r})')


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """
    Release the domain's lock; in the controlling process, end without C++ static destructors.

    A process that has made DDS participants can abort in its C++ static destructors at
    interpreter exit ("terminate called without an active exception", ros2/rclpy#1484) when a
    daemon thread still waits in an rclpy wait set or a participant was never deleted: after
    every test had passed, CI once got exit code 134 that way. Once pytest has reported, the
    process ends with os._exit and pytest's own exit status. xdist workers return normally:
    their report still has to reach the controller.
    """
    handle = _held.pop('handle', None)
    if handle is not None:
        handle.close()     # releases the flock
    if 'exitstatus' in _held and not hasattr(config, 'workerinput'):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_held['exitstatus'])


@pytest.fixture(scope='session', autouse=True)
def ros_domain_id():
    """Return the DDS domain this session took (also in os.environ['ROS_DOMAIN_ID'])."""
    assert os.environ.get('ROS_DOMAIN_ID') == str(_held['domain_id']), \
        'ROS_DOMAIN_ID changed after the session took its domain'
    return _held['domain_id']
