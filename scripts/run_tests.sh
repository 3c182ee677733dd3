#!/usr/bin/env bash
# Every test of the workspace, in the built workspace (run by `make test`; `make test-fast`
# passes --fast: the unit tests only). Each run gets its own ROS_DOMAIN_ID (the root
# conftest.py takes a free one in 1..232 and locks it, or locks the one exported; each
# pytest-xdist worker takes one of its own) and localhost-only discovery, so parallel runs on
# one machine never see each other's nodes.
#
# Two passes: the tests without a DDS graph (ROS-free: geometry, physics, the state machines)
# on every core with pytest-xdist, then the integration tests, whose cells of several
# processes already fill the cores and whose timing a second worker would disturb, one at a
# time. Both passes run; the exit code is the first failure's.
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "${WS}/scripts/env.sh"
cd "${WS}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export PYTHONDONTWRITEBYTECODE=1
export MPLBACKEND=Agg
TESTS=(src/pivot_planner/test src/pivot_executor/test src/pivot_workcell_sim/test
       src/pose_sensor_sim/test src/pivot_bringup/test test)
FAST=0
if [[ "${1:-}" == "--fast" ]]; then FAST=1; shift; fi
WORKERS="${PIVOT_TEST_WORKERS:-$(nproc)}"
PARALLEL=()
if python -c 'import xdist' 2>/dev/null && (( WORKERS > 1 )); then
    PARALLEL=(-n "${WORKERS}" --dist loadfile)
fi
run() {
    python -m pytest -p no:cacheprovider -q --durations=15 \
        --ros-domain-id "${ROS_DOMAIN_ID:-auto}" "${TESTS[@]}" "$@"
}
echo "[test] ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-auto} (${PIVOT_ROS_MODE} ROS 2 Jazzy)"
if (( FAST )); then
    echo "[test] unit tests (${WORKERS} workers)"
    run -m "not integration and not slow" "${PARALLEL[@]}" "$@"
    exit
fi
status=0
echo "[test] pass 1 of 2: tests without a DDS graph (${WORKERS} workers)"
run -m "not integration" "${PARALLEL[@]}" "$@" || status=$?
echo "[test] pass 2 of 2: integration tests (one at a time)"
run -m "integration" "$@" || { rc=$?; (( status )) || status=${rc}; }
exit "${status}"
