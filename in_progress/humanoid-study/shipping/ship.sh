#!/bin/bash
# Ship the finished reset-0.15 Humanoid run: copy it into the shipped folder, evaluate it, write
# its dense front, and keep the summary and the front's shape in out/ for fill.py.
set -eo pipefail
cd "$(dirname "$0")/../../.."
source .venv/bin/activate
export AMENT_PREFIX_PATH=$PWD/.venv ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=44
out=in_progress/humanoid-study/shipping/out
run=in_progress/humanoid-study/reset-0.15/seed=470241
dst=hypermorl_ros/shipped/MO-Humanoid-v2
mkdir -p $out
test -f $run/model.safetensors
cp $run/model.safetensors $run/config.yaml $run/log.csv $dst/
rm -f $dst/dense_front.json
date; hypermorl-evaluate --model $dst --out $dst/results.json --plots $dst 2>&1 | tail -5
date; hypermorl-query --model MO-Humanoid-v2 --maximize speed --json > $out/query.json
hypermorl-report summary $dst > $out/summary.txt
python docs/design/front_shape.py $dst/results.json > $out/shape.txt
date
