#!/usr/bin/env bash
# The main job (run by `make demo`): the whole simulated feeding cell.
#   1. the planner's matrix and a plan for the bundled Fig. 3-like part (pivot-plan);
#   2. planner, pose sensor, workcell sim and executor as separate processes feeding 20 of
#      that part into its target pose, with a report and a timeline figure.
# DEMO_ARGS passes options to pivot-feeder-demo, e.g. DEMO_ARGS="--video --parts 10".
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "${WS}/scripts/env.sh"
mkdir -p "${WS}/out"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 101 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
parts="$(python -c 'from ament_index_python.packages import get_package_share_directory as d; print(d("pivot_planner"))')/parts"
"${WS}/scripts/ros2run" pivot_planner pivot-plan matrix "${parts}/notched_block.yaml" --mu 0.5 \
    --json "${WS}/out/notched_block_matrix.json" --figure "${WS}/out/notched_block_matrix.png"
"${WS}/scripts/ros2run" pivot_planner pivot-plan path "${parts}/notched_block.yaml" --mu 0.5 \
    --from 4 --to 0 --json "${WS}/out/notched_block_path.json"
echo "[demo] the feeding cell: 4 processes, 20 parts (a few minutes)"
# shellcheck disable=SC2086
"${WS}/scripts/ros2run" pivot_bringup pivot-feeder-demo --out "${WS}/out" ${DEMO_ARGS:-}
echo "[demo] wrote out/demo_report.txt, out/demo_timeline.png, out/notched_block_matrix.{json,png}"
