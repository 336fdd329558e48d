# Source me: the environment coopsearch runs in with the embedded ROS 2 Jazzy wheels.
#   source scripts/env.sh              venv + ROS prefix + workspace overlay (install/)
#   source scripts/env.sh --no-overlay venv + ROS prefix only (used to build)
# On a machine with a real ROS 2 Jazzy install use
#   source /opt/ros/jazzy/setup.bash && source install/setup.bash instead.
_cs_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "${_cs_root}/.venv/bin/activate"
export AMENT_PREFIX_PATH="${VIRTUAL_ENV}${AMENT_PREFIX_PATH:+:${AMENT_PREFIX_PATH}}"
export CMAKE_PREFIX_PATH="${VIRTUAL_ENV}${CMAKE_PREFIX_PATH:+:${CMAKE_PREFIX_PATH}}"
export LD_LIBRARY_PATH="${VIRTUAL_ENV}/lib${LD_LIBRARY_PATH:+:${LD_LIBRARY_PATH}}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
if [ "${1:-}" != "--no-overlay" ] && [ -f "${_cs_root}/install/setup.bash" ]; then
  # shellcheck disable=SC1091
  source "${_cs_root}/install/setup.bash"
fi
unset _cs_root
