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
The cell's managed nodes (rclpy.lifecycle): the transitions every node shares.

A ManagedNode declares its parameters in its constructor and nothing else; the subclass
hooks do the work of each transition:

- ``_configure()``: read the parameters, load the parts, build what the node holds (the
  world, the library, the ledger) and create its topics and services. A PivotPlannerError (a
  missing parts_dir, a bad gripper file) is the reason a configure fails: it is logged and the
  transition answers FAILURE; the node stays unconfigured, with nothing left of the attempt.
- ``_activate()`` / ``_deactivate()``: start and pause feeding (timers, the belt, frames,
  picks). Lifecycle publishers publish only while the node is active.
- ``_release()``: give back what ``_configure`` built. Every publisher, subscription,
  client, service, timer and action server created since the configure began is destroyed
  here by the base class, so a subclass only closes what is not a ROS entity.

Shutdown works from every state (it deactivates and releases what there is). An exception in
a hook is logged with its traceback and fails the transition instead of escaping into the
executor. ``autostart`` (a parameter, default true) configures and activates the node at the
end of its construction, as `ros2 run` and the cell's tests expect; with autostart false the
node waits for the line supervisor (``pivot-feeder-ctl lifecycle <node> configure``).

rclpy has no public accessor of the current lifecycle state in Jazzy: ``lifecycle_state``
reads it from the state machine (one place, should that change).
"""

import traceback

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.lifecycle.publisher import LifecyclePublisher

from .core import PivotPlannerError
from .diagnostics import managed_health

__all__ = ['ManagedNode', 'TransitionCallbackReturn', 'lifecycle_state']

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE


def lifecycle_state(node) -> str:
    """
    Return the node's lifecycle state label.

    One of unconfigured, inactive, active, finalized, or a transition state (configuring, ...)
    while one runs.
    """
    return node._state_machine.current_state[1]


class ManagedNode(LifecycleNode):
    """
    A cell node under the lifecycle; see the module docstring for the hooks.

    ``configure_time``: parameters read at configure. A change of one is refused unless
    the node is unconfigured (the reason says to clean it up first): a value the running node
    would not use is worse than a refusal.
    """

    def __init__(self, node_name, configure_time=(), **kwargs):
        super().__init__(node_name, **kwargs)
        self.declare_parameter('autostart', True, ParameterDescriptor(
            description='configure and activate at start-up; false: stay unconfigured until '
                        'the line supervisor drives the lifecycle (change_state)',
            read_only=True))
        self._configure_time = frozenset(configure_time)
        self._configure_failure = ''    # why the last configure failed ('' = it did not)
        self._is_active = False         # between _activate and _deactivate
        self._unmanaged_entities = None  # the node's own entities, before configure
        self.add_on_set_parameters_callback(self._refuse_configure_time_change)
        self._answer_every_change_state()

    def _answer_every_change_state(self):
        """
        Make change_state answer success false to a transition the state does not have.

        rclpy's change_state service raises on a transition the current state does not
        have (activate while unconfigured): the client would never get an answer. Answer
        success false instead, with the reason in the log.
        """
        service = self._service_change_state
        serve = service.callback

        def answer(request, response):
            try:
                return serve(request, response)
            except Exception as error:  # a service must answer
                transition = request.transition.label or request.transition.id
                self.get_logger().error(f'change_state refused: transition {transition} in '
                                        f'state {lifecycle_state(self)}: {error}')
                response.success = False
                return response
        service.callback = answer

    # -- start-up ----------------------------------------------------------------------------
    def start_managed(self):
        """
        End the subclass constructor: with autostart, configure and activate.

        A configure that fails raises PivotPlannerError with its reason (run_node: one line,
        exit 1), since no supervisor is there to try again.
        """
        if not self.get_parameter('autostart').value:
            self.get_logger().info('autostart false: unconfigured, waiting for the line '
                                   'supervisor (change_state configure)')
            return
        if self.trigger_configure() != SUCCESS:
            reason = f'configure failed: {self._configure_failure}'
        elif self.trigger_activate() != SUCCESS:
            reason = 'activate failed (see the log)'
        else:
            return
        self.destroy_node()   # the constructor does not return it: nobody else would
        raise PivotPlannerError(reason)

    # -- hooks (subclasses) ------------------------------------------------------------------
    def _configure(self):
        """Read the parameters, build the node's state and its topics and services."""

    def _activate(self):
        """Start feeding."""

    def _deactivate(self):
        """Pause feeding; keep the state."""

    def _release(self):
        """Close what _configure built that is not a ROS entity (the world, a file)."""

    # -- transitions -------------------------------------------------------------------------
    def on_configure(self, state):
        self._unmanaged_entities = self._entities()
        try:
            self._configure()
        except Exception as error:  # a transition must answer, not raise
            self._configure_failure = str(error) if isinstance(error, PivotPlannerError) \
                else f'{type(error).__name__}: {error}'
            self.get_logger().error(f'configure failed: {self._configure_failure}' + (
                '' if isinstance(error, PivotPlannerError) else f'\n{traceback.format_exc()}'))
            self._release_all()
            return FAILURE
        self._configure_failure = ''
        self.get_logger().info('configured (inactive)')
        return super().on_configure(state)

    def on_activate(self, state):
        result = super().on_activate(state)    # lifecycle publishers on
        if result != SUCCESS:
            return result
        self._is_active = True
        if not self._run_hook('activate', self._activate):
            self._is_active = False
            super().on_deactivate(state)
            return FAILURE
        self.get_logger().info('active')
        return SUCCESS

    def on_deactivate(self, state):
        # Not active from here on (no command goes out), but the hook may still publish (the
        # belt's stop) before the lifecycle publishers stop.
        self._is_active = False
        ok = self._run_hook('deactivate', self._deactivate)
        result = super().on_deactivate(state)
        self.get_logger().info('inactive')
        return result if ok else TransitionCallbackReturn.ERROR

    def on_cleanup(self, state):
        ok = self._release_all()
        self.get_logger().info('cleaned up (unconfigured)')
        return super().on_cleanup(state) if ok else TransitionCallbackReturn.ERROR

    def on_shutdown(self, state):
        """From any primary state: pause if active, release if configured."""
        if state.label == 'active':
            self._is_active = False
            self._run_hook('deactivate', self._deactivate)
            super().on_deactivate(state)
        if state.label in ('active', 'inactive'):
            self._release_all()
        self.get_logger().info('shut down (finalized)')
        return super().on_shutdown(state)

    def on_error(self, state):
        """Release everything after a transition raised: back to unconfigured."""
        self._is_active = False
        self._release_all()
        return SUCCESS

    def _run_hook(self, name, hook):
        try:
            hook()
            return True
        except Exception as error:  # a transition must answer, not raise
            self.get_logger().error(f'{name} failed: {type(error).__name__}: {error}\n'
                                    f'{traceback.format_exc()}')
            return False

    def _release_all(self):
        ok = self._run_hook('cleanup', self._release)
        return self._run_hook('cleanup (entities)', self._destroy_configured_entities) and ok

    # -- entities ----------------------------------------------------------------------------
    def _entities(self):
        return {'publishers': set(self.publishers), 'subscriptions': set(self.subscriptions),
                'clients': set(self.clients), 'services': set(self.services),
                'timers': set(self.timers), 'waitables': set(self.waitables)}

    def _destroy_configured_entities(self):
        """
        Destroy what exists now and did not before the configure.

        That is what _configure and _activate made, or what came later (a publisher re-created
        by reset_world).
        """
        before = self._unmanaged_entities
        if before is None:
            return
        now = self._entities()
        for publisher in now['publishers'] - before['publishers']:
            if isinstance(publisher, LifecyclePublisher):
                self.destroy_lifecycle_publisher(publisher)
            else:
                self.destroy_publisher(publisher)
        for subscription in now['subscriptions'] - before['subscriptions']:
            self.destroy_subscription(subscription)
        for client in now['clients'] - before['clients']:
            self.destroy_client(client)
        for service in now['services'] - before['services']:
            self.destroy_service(service)
        for timer in now['timers'] - before['timers']:
            self.destroy_timer(timer)
        # What is left: action servers (the QoS event handlers of the publishers and
        # subscriptions went with them).
        for waitable in set(self.waitables) - before['waitables']:
            waitable.destroy()
            if waitable in set(self.waitables):
                self.remove_waitable(waitable)
        self._unmanaged_entities = None

    # -- parameters and health ---------------------------------------------------------------
    def _refuse_configure_time_change(self, parameters):
        state = lifecycle_state(self)
        for parameter in parameters:
            if parameter.name not in self._configure_time or state == 'unconfigured' or \
                    not self.has_parameter(parameter.name):
                continue
            if parameter.value != self.get_parameter(parameter.name).value:
                return SetParametersResult(successful=False, reason=(
                    f'{parameter.name} is read at configure and the node is {state}: clean '
                    f'it up first (pivot-feeder-ctl lifecycle {self.get_name()} deactivate, '
                    f'cleanup), then set it and configure again'))
        return SetParametersResult(successful=True)

    def managed_health(self, health, inactive_values=None):
        """
        Return a health callable for publish_diagnostics that knows the lifecycle state.

        It reports ``health()`` while active; in the other states what the state is (and why a
        configure failed), with ``inactive_values()`` while configured but inactive. Every
        report carries the lifecycle state.
        """
        def report():
            state = lifecycle_state(self)
            return managed_health(state, health if state == 'active' else None,
                                  self._configure_failure,
                                  inactive_values() if inactive_values is not None and
                                  state == 'inactive' else ())
        return report
