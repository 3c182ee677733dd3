#!/usr/bin/env bash
# Benchmarks (not tests): planner scaling. Results are printed and written to out/bench/.
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "${WS}/scripts/env.sh"
mkdir -p "${WS}/out/bench"
python "${WS}/bench/bench_planner.py" --out "${WS}/out/bench/planner.md"
python "${WS}/bench/bench_planner_node.py" --out "${WS}/out/bench/planner_node.md"
python "${WS}/bench/bench_workcell.py" --out "${WS}/out/bench/workcell.md"
python "${WS}/bench/bench_tumbling.py" --out "${WS}/out/bench/tumbling.md"
python "${WS}/bench/bench_transient_drop.py" --drops 100 --out "${WS}/out/bench/transient_drop.md"
python "${WS}/bench/bench_throughput.py" --out "${WS}/out/bench/throughput" --report "${WS}/out/bench/throughput.md"
python "${WS}/bench/bench_set_downs.py" --out "${WS}/out/bench/set_downs.md"
