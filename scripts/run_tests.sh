#!/usr/bin/env bash
# Every test of the workspace, in the built workspace (run by `make test`; `make test-fast`
# passes -m "not integration and not slow"). Each run gets its own ROS_DOMAIN_ID (the root
# conftest.py takes a free one in 1..232 and locks it, or locks the one exported) and
# localhost-only discovery, so parallel runs on one machine never see each other's nodes.
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "${WS}/scripts/env.sh"
cd "${WS}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export PYTHONDONTWRITEBYTECODE=1
export MPLBACKEND=Agg
echo "[test] ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-auto} (${PIVOT_ROS_MODE} ROS 2 Jazzy)"
exec python -m pytest -p no:cacheprovider -q --ros-domain-id "${ROS_DOMAIN_ID:-auto}" \
    src/pivot_planner/test src/pivot_executor/test src/pivot_workcell_sim/test src/pose_sensor_sim/test \
    src/pivot_bringup/test test "$@"
