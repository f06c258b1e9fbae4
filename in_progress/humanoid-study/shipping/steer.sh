#!/bin/bash
set -eo pipefail
cd "$(dirname "$0")/../../.."; source .venv/bin/activate
mkdir -p in_progress/humanoid-study/shipping/out
export AMENT_PREFIX_PATH=$PWD/.venv ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=45
for t in 0 0.5 2; do date; hypermorl-steering --model MO-Humanoid-v2 --ramp-time $t --out $PWD/in_progress/humanoid-study/shipping/out/steer_$t.json --quiet | tail -3; done; date
