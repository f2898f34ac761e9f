#!/usr/bin/env bash
# One GPU-machine session after staging (docs/gpu_session.md): CUDA tests, benchmarks, then trainings
# side by side until the time is up. Writes logs and the last checkpoint of each run under $OUT.
# Usage: bash tools/gpu_site/session.sh bench            (tests + benchmarks, ~2 min)
#        bash tools/gpu_site/session.sh train <seconds>  (the trainings; graph flags if bench's tests passed)
#        bash tools/gpu_site/session.sh all <seconds>    (both in one call: no idle gap for the pool to reclaim)
set -u
PHASE=${1:-bench}
TRAIN_S=${2:-400}
test -f /root/site/.ready || { echo "GPU machine is fresh: stage again"; exit 3; }
export PYTHONPATH=/root/site:$PWD/tools/gpu_site:$PWD PYTHONUNBUFFERED=1 WARP_CACHE_PATH=/root/wcache
quiet() { grep --line-buffered -v "^Module \|^Warp \|^   "; }
graph_flags() {  # the CUDA-graph options, if the PopSAN CUDA tests of the bench phase passed
  if grep -q " passed" /root/tests_popsan.txt 2>/dev/null && ! grep -q "failed" /root/tests_popsan.txt; then
    echo "policy.graph_inference=true"  # the default; spelled out so the logs say it
  fi
}

if [ "$PHASE" = bench ] || [ "$PHASE" = all ]; then
timeout 120 python -m pytest -q tests/test_popsan.py 2>&1 | tail -3 | tee $OUT/tests_popsan.txt
cp $OUT/tests_popsan.txt /root/tests_popsan.txt
G=$(graph_flags); echo "graph flags: ${G:-none}"
timeout 60 python tools/profile.py snn batch=4096,32768 timesteps=5 reps=20 2>&1 | quiet > $OUT/snn.txt
tail -4 $OUT/snn.txt
timeout 150 python tools/profile.py train task=a1 num_envs=4096 iterations=5 $G 2>&1 | quiet > $OUT/train_a1.txt
grep -v "^ " $OUT/train_a1.txt | tail -12
[ "$PHASE" = bench ] && exit 0
fi

G=$(graph_flags); echo "graph flags: ${G:-none}"

R=/root/runs  # outside $OUT: what comes back must lie at most a folder or two deep, so it is copied flat below
timeout $TRAIN_S python tools/train.py task=a1_flat num_envs=4096 actor=popsan max_iterations=500 save_interval=50 \
  run_name=popsan log_root=$R $G > $OUT/a1_flat_popsan.log 2>&1 &
timeout $TRAIN_S python tools/train.py task=a1_flat num_envs=4096 actor=mlp max_iterations=500 save_interval=50 \
  run_name=mlp log_root=$R > $OUT/a1_flat_mlp.log 2>&1 &
timeout $TRAIN_S python tools/train.py task=humanoid num_envs=4096 max_iterations=1500 save_interval=50 \
  run_name=popsan log_root=$R $G > $OUT/humanoid_popsan.log 2>&1 &
wait
for d in $R/*/*; do  # the last checkpoint and the TensorBoard events of each run, as <task>__<run>__<file>
  name=$(basename $(dirname $d))__$(basename $d)
  last=$(ls $d/model_*.pt 2>/dev/null | sort -V | tail -1)
  [ -n "$last" ] && cp $last $OUT/${name}__$(basename $last)
  for e in $d/events.out.tfevents*; do [ -f "$e" ] && cp $e $OUT/${name}__tfevents; done
done
ls -la $OUT
for f in $OUT/*.log; do echo "== $f"; tail -c 400 $f | tr '\r' '\n' | tail -4; done
