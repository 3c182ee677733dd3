# Environment of the workspace: source this file (bash) after scripts/setup.sh has run.
# Picks the same ROS 2 Jazzy that setup.sh built against: /opt/ros/jazzy when present,
# the PyPI wheels inside .venv otherwise.
PIVOT_WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PIVOT_VENV="${PIVOT_WS}/.venv"
export PIVOT_WS PIVOT_VENV

if [ -f /opt/ros/jazzy/setup.bash ] && [ "${PIVOT_USE_WHEELS:-0}" != "1" ]; then
    PIVOT_ROS_MODE=system
    # shellcheck disable=SC1091
    set +u; source /opt/ros/jazzy/setup.bash; set -u 2>/dev/null || true
else
    PIVOT_ROS_MODE=wheels
    # The venv root is the ament prefix of the wheels.
    export AMENT_PREFIX_PATH="${PIVOT_VENV}${AMENT_PREFIX_PATH:+:${AMENT_PREFIX_PATH}}"
    export CMAKE_PREFIX_PATH="${PIVOT_VENV}${CMAKE_PREFIX_PATH:+:${CMAKE_PREFIX_PATH}}"
fi
export PIVOT_ROS_MODE

if [ -d "${PIVOT_VENV}/bin" ]; then
    export VIRTUAL_ENV="${PIVOT_VENV}"
    export PATH="${PIVOT_VENV}/bin:${PATH}"
fi

if [ -f "${PIVOT_WS}/install/setup.bash" ]; then
    # shellcheck disable=SC1091
    set +u; source "${PIVOT_WS}/install/setup.bash"; set -u 2>/dev/null || true
fi
