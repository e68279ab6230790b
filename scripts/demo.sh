#!/usr/bin/env bash
# Quick start 1: set everything up (first use only) and run the flagship experiment:
# cascaded PID on the circle, two-flywheel rig coupled, through the ROS 2 nodes. Each run
# writes a fresh results/flywheel-pid-circle-coupled-<YYYYmmdd-HHMMSS>/ (as ros2 bag record
# names its bags), so running it again is normal; the latest metrics go to
# results/flywheel-pid-circle-coupled.json.
set -eo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$repo/scripts/setup_env.sh"
cd "$repo"
exec flexarm run flywheel-pid-circle-coupled --json "results/flywheel-pid-circle-coupled.json" "$@"
