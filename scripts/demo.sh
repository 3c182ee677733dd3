#!/usr/bin/env bash
# The main job (run by `make demo`): plan pivot grasps for the bundled Fig. 3-like part.
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "${WS}/scripts/env.sh"
mkdir -p "${WS}/out"
parts="$(python -c 'from ament_index_python.packages import get_package_share_directory as d; print(d("pivot_planner"))')/parts"
"${WS}/scripts/ros2run" pivot_planner pivot-plan matrix "${parts}/notched_block.yaml" --mu 0.5 \
    --json "${WS}/out/notched_block_matrix.json" --figure "${WS}/out/notched_block_matrix.png"
"${WS}/scripts/ros2run" pivot_planner pivot-plan path "${parts}/notched_block.yaml" --mu 0.5 \
    --from 4 --to 0 --json "${WS}/out/notched_block_path.json"
echo "[demo] wrote out/notched_block_matrix.{json,png}, out/notched_block_matrix_poses.png and out/notched_block_path.json"
