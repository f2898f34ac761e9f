#!/usr/bin/env bash
# One GPU-machine call after staging (docs/gpu_session.md): CUDA tests, benchmarks, then trainings side by
# side until the time is up. Writes logs and the last checkpoint of each run flat under $OUT.
# Usage: bash tools/gpu_site/session.sh bench             (CUDA tests + SNN, train and env benchmarks)
#        bash tools/gpu_site/session.sh train <seconds>   (the trainings of RUNS below, resumed where they stand)
#        bash tools/gpu_site/session.sh all <seconds>     (both in one call, the trainings ending <seconds> after
#                                                          the call's start: no idle gap for the pool to reclaim)
#        bash tools/gpu_site/session.sh extra             (train benchmark with policy.backward_tf32 and at 16384
#                                                          envs, env of the other robots)
#        bash tools/gpu_site/session.sh bwtrain <seconds> (the train benchmark with policy.backward_tf32 and with
#                                                          policy.weight_tf32 too, then the trainings until
#                                                          <seconds> after the call's start)
#        bash tools/gpu_site/session.sh quick             (the bench's essentials in ~5 min)
#        bash tools/gpu_site/session.sh snn               (graph tests + SNN benchmark, ~2 min)
# A training goes on from, in this order: its run folder under /root/runs (an earlier call on this machine),
# or a checkpoint carried in .devwheels/ckpt/<task>__<stamp>_<run>__model_N.pt (one that came back in $OUT).
set -u
PHASE=${1:-bench}
TRAIN_S=${2:-400}
test -f /root/site/.ready || { echo "GPU machine is fresh: stage again"; exit 3; }
export PYTHONPATH=/root/site:$PWD/tools/gpu_site:$PWD PYTHONUNBUFFERED=1 WARP_CACHE_PATH=/root/wcache
# kernels compiled on this machine are newer than this mark (the carried cache keeps its archive's times): they go
# back in the pack as wcache_new.tar, to merge into .devwheels/wc (Newton's contact kernels depend on the device
# they are built for, so tools/precompile.py on the CPU cannot produce the GPU's variants of them)
[ -f /root/wcache_marker ] || touch /root/wcache_marker
# drops Warp's module-load lines and its start-up banner (not the profiler tables' indented rows)
quiet() { grep --line-buffered -v '^Module \|^Warp \|^   CUDA \|^   Devices:\|^     "\|^   Kernel cache:\|^     /'; }
R=/root/runs  # outside $OUT: what comes back must lie at most a folder deep, so it is copied flat below

# name | task | extra arguments (max_iterations is each acceptance point). On 2026-12-14 (evening, H200) neither
# the gait clock nor tracking x5 lifted the A1-flat PopSAN (0.24 / 0.30 at 400-500; the MLP 0.93). The
# checkpoints of the earlier leases were lost with the development machine (2026-12-14 late), so every run
# starts afresh: the MLP beside the PopSAN variants (the acceptance's "trained the same way", and the teacher
# for later distillations), the PopSAN with the humanoid's narrower first layer (256, 256, 256; on the CPU its
# mean jumps a third as far under weight noise as the (512, 256, 128) one's), the PopSAN with PPO's KL penalty
# (ppo.kl_coef 1 and 0.3: a pull back on the samples the clip no longer holds; on the CPU, 64 A1 envs x 60
# iterations, 1 and 10 halve / divide by twelve the realised update KL at the same tracking, while on a contextual
# bandit 1 and 10 slow the PopSAN's learning 2x and 15x within 50 iterations), and the PopSAN of the paper's
# A1 set-up, RMA's phase 1 (rma.phase=base: the actor also sees a latent of friction, base mass and motor
# strengths; 2026-12-15, replacing kl_coef 0.3, since on the bandit no penalty changed the ratio of learning to
# jitter). The rough runs (1500
# iterations each: Cassie, ANYmal-C, the A1-rough MLP) need a lease of their own, with their checkpoints kept.
# RUNS_OVERRIDE (same format) replaces the list for one call. `init=@<name>` (or `teacher=@<name>`) in a run's
# arguments starts it once the run <name> above it has ended (e.g. a PPO fine-tune of a distillation, or a
# distillation from an MLP still training), from that run's folder.
RUNS="a1_flat_mlp|a1_flat|actor=mlp max_iterations=500
a1_flat_popsan_h256|a1_flat|actor=popsan max_iterations=500 policy.actor_hidden_dims=[256,256,256]
a1_flat_popsan_kl1|a1_flat|actor=popsan max_iterations=500 ppo.kl_coef=1.0
a1_flat_popsan_rma|a1_flat|actor=popsan max_iterations=500 rma.phase=base"
RUNS=${RUNS_OVERRIDE:-$RUNS}

if [ "$PHASE" = bench ] || [ "$PHASE" = all ] || [ "$PHASE" = quick ] || [ "$PHASE" = snn ]; then
  # quick: the essentials in ~5 min, for a session with little device time left (no traces, fewer iterations);
  # snn: only the graph tests and the SNN benchmark (~2 min), the trainings' gate
  Q=0; [ "$PHASE" = quick ] || [ "$PHASE" = snn ] && Q=1
  # CUDA tests first: the training CUDA graphs' (SNN kernels only: quick to compile), whose passing lets the
  # train benchmark and the trainings below use them. The heightfield and env-graph tests compile MuJoCo Warp
  # kernels the carried cache lacks (200 s were not enough on 2026-12-14): they run beside the trainings
  # (train phase, TESTS_B). TESTS=all runs every CUDA test here instead.
  sel=${TESTS:-"graph_training or graph_inference"}
  [ "$sel" = all ] && sel="cuda or tf32 or mismatched"
  timeout 240 python -m pytest -q -p no:cacheprovider tests -k "$sel" 2>&1 | tail -60 > $OUT/tests_cuda.txt
  tail -4 $OUT/tests_cuda.txt
  tail -1 $OUT/tests_cuda.txt | grep -q " passed" && ! grep -q "FAILED tests/test_graph_training\|ERROR tests/test_graph" \
    $OUT/tests_cuda.txt && touch /root/graph_ok
  [ -f /root/graph_ok ] && echo "training CUDA graphs: tests passed"
  TRACE=true; ITS=5; [ $Q = 1 ] && TRACE=false && ITS=3
  timeout 90 python tools/profile.py snn batch=${SNN_BATCH:-4096} timesteps=5 reps=20 trace=$TRACE 2>&1 | quiet > $OUT/snn.txt
  grep -A3 "^ batch" $OUT/snn.txt
  if [ $Q = 0 ]; then
    timeout 60 python tools/profile.py snn batch=24576 timesteps=5 reps=10 obs=235 2>&1 | quiet > $OUT/snn_rough.txt
    grep -A2 "^ batch" $OUT/snn_rough.txt
  fi
  G=""; [ -f /root/graph_ok ] && G="policy.graph_training=true"
  if [ "$PHASE" != snn ]; then
    timeout 200 python tools/profile.py train task=a1 num_envs=4096 iterations=$ITS trace=$TRACE kernels=$TRACE $G 2>&1 \
      | quiet > $OUT/train_a1.txt
    grep "^# \|per iteration" $OUT/train_a1.txt | tail -8
    timeout 90 python tools/profile.py env task=a1 num_envs=4096 steps=100 2>&1 | quiet > $OUT/env_a1.txt
    tail -14 $OUT/env_a1.txt
    # the same with MuJoCo Warp's own heightfield contacts (the default before 2026-12-14: impossible depths)
    timeout 80 python tools/profile.py env task=a1 num_envs=4096 steps=100 sim.contacts=mujoco 2>&1 | quiet > $OUT/env_a1_mjc.txt
    tail -8 $OUT/env_a1_mjc.txt
  fi
fi

if [ "$PHASE" = extra ] || [ "$PHASE" = bwtrain ]; then
  # the PopSAN's backward in single TF32 products (policy.backward_tf32) against the exact split, same call
  G=""; [ -f /root/graph_ok ] && G="policy.graph_training=true"
  # (trace: torch.profiler's per-op table of one PPO update of each actor: where the PopSAN's learning time goes)
  timeout 200 python tools/profile.py train task=a1 num_envs=4096 iterations=3 policy.backward_tf32=true $G \
    trace=true kernels=false 2>&1 | quiet > $OUT/train_a1_bwtf32.txt
  grep "^# [^t]\|per iteration" $OUT/train_a1_bwtf32.txt | tail -8
  grep -A14 "^# trace" $OUT/train_a1_bwtf32.txt
  # and with the synapses computing with TF32-rounded weights (policy.weight_tf32: one product per layer in the
  # forward instead of the split's two), after its CUDA tests
  timeout 120 python -m pytest -q -p no:cacheprovider tests/test_weight_tf32.py 2>&1 | tail -3 > $OUT/tests_weight_tf32.txt
  cat $OUT/tests_weight_tf32.txt
  timeout 150 python tools/profile.py train task=a1 num_envs=4096 iterations=3 actors=popsan policy.backward_tf32=true \
    policy.weight_tf32=true $G kernels=false 2>&1 | quiet > $OUT/train_a1_wtf32.txt
  grep "^# [^t]\|per iteration" $OUT/train_a1_wtf32.txt | tail -4
fi

if [ "$PHASE" = extra ]; then
  timeout 200 python tools/profile.py train task=a1 num_envs=16384 iterations=3 2>&1 | quiet > $OUT/train_a1_16384.txt
  grep -v "^ " $OUT/train_a1_16384.txt | tail -12
  for t in anymal_c cassie humanoid; do
    timeout 90 python tools/profile.py env task=$t num_envs=4096 2>&1 | quiet > $OUT/env_$t.txt
    tail -8 $OUT/env_$t.txt
  done
fi

if [ "$PHASE" = train ] || [ "$PHASE" = all ] || [ "$PHASE" = bwtrain ]; then
  [ "$PHASE" != train ] && TRAIN_S=$((TRAIN_S - SECONDS))
  [ $TRAIN_S -gt 60 ] || { echo "no time left for training ($TRAIN_S s)"; exit 0; }
  # checkpoints carried back in: each becomes a run folder to resume (/root/ckpt_in: copied there by a call of
  # their own, where carrying them with p5 and the kernel cache would pass the 64 MiB a call may carry)
  # (checkpoints/carry/: stripped ones committed to travel between development machines, resumed with
  # fresh_optimizer=true, which a full checkpoint's resume ignores)
  for f in .devwheels/ckpt/*__model_*.pt /root/ckpt_in/*__model_*.pt checkpoints/carry/*__model_*.pt; do
    [ -f "$f" ] || continue
    b=$(basename $f); task=${b%%__*}; rest=${b#*__}; run=${rest%%__*}
    [ -d $R/$task/$run ] || { mkdir -p $R/$task/$run && cp $f $R/$task/$run/${rest#*__}; }
  done
  # the CUDA tests that need long MuJoCo Warp compiles, once per machine, beside the trainings
  if [ ! -f /root/tests_b_started ] && [ "${TESTS_B:-1}" != 0 ]; then
    touch /root/tests_b_started
    timeout $((TRAIN_S - 20)) python -m pytest -q -p no:cacheprovider tests \
      -k "${TESTS_B_SEL:-heightfield and cuda or never_synchronises}" > $OUT/tests_cuda_b.txt 2>&1 &
  fi
  T0=$SECONDS
  while IFS='|' read -r name task args; do
    # single-stage PopSAN runs replay their PPO update from CUDA graphs once this machine's tests passed
    [ -f /root/graph_ok ] && [[ "$args" == *popsan* ]] && [[ "$args" != *stages=* ]] && args="$args policy.graph_training=true"
    dir=$(ls -d $R/$task/*_$name 2>/dev/null | tail -1)
    if [ -n "$dir" ]; then what="resume=$dir fresh_optimizer=true $(echo $args | grep -o 'max_iterations=[0-9]*')"
    else what="task=$task num_envs=4096 save_interval=25 run_name=$name log_root=$R $args"; fi
    echo "$name: $what"
    if [[ -z "$dir" && "$what" == *"=@"* ]]; then
      # <key>=@<run> (init=, teacher=, kickstart.teacher=): starts once every such run of this list has ended
      # (neither started afresh, run_name=<run>, nor resumed, resume=<folder>_<run>), from its run folder, for
      # the time left
      deps=$(echo "$what" | grep -o '=@[A-Za-z0-9_]*' | cut -d@ -f2 | sort -ru)  # longest first: no name is another's prefix
      (for dep in $deps; do
         while ! ls -d $R/$task/*_$dep >/dev/null 2>&1 || pgrep -f "[_=]$dep( |\$)" >/dev/null; do sleep 5; done
       done
       for dep in $deps; do what=${what//=@$dep/=$(ls -d $R/$task/*_$dep | tail -1)}; done
       left=$((TRAIN_S - SECONDS + T0))
       echo "$name: after $(echo $deps), $left s: $what" >> $OUT/$name.log
       [ $left -gt 60 ] && OMP_NUM_THREADS=2 timeout -k 30 $left python tools/train.py $what >> $OUT/$name.log 2>&1) &
      continue
    fi
    OMP_NUM_THREADS=2 timeout -k 30 $TRAIN_S python tools/train.py $what >> $OUT/$name.log 2>&1 &
  done <<< "$RUNS"
  wait
  # what comes back: at most 8 files of at most 16 MiB, 64 MiB together, so everything (the last checkpoint of each
  # run as <task>__<run>__model_N.pt, the console logs, the TensorBoard events, the bench outputs) goes into one
  # gzipped tar split in 15 MB parts: `cat pack.tgz.part.* | tar -xz` here
  mkdir -p /root/pack
  for d in $R/*/*; do
    name=$(basename $(dirname $d))__$(basename $d)
    last=$(ls $d/model_*.pt 2>/dev/null | sort -V | tail -1)
    [ -n "$last" ] && cp $last /root/pack/${name}__$(basename $last)
    mkdir -p /root/pack/tb/$name && cp $d/events.out.tfevents* /root/pack/tb/$name/ 2>/dev/null
  done
  for f in $OUT/*.log; do echo "== $f"; tail -c 600 $f | tr '\r' '\n' | grep -v "^$" | tail -3; done
  [ -f $OUT/tests_cuda_b.txt ] && { echo "== CUDA tests beside the trainings"; tail -5 $OUT/tests_cuda_b.txt; }
  mv $OUT/*.log $OUT/*.txt /root/pack/ 2>/dev/null
  new_kernels=$(cd /root/wcache && find . -mindepth 2 -maxdepth 2 -type d -newer /root/wcache_marker 2>/dev/null)
  [ -n "$new_kernels" ] && (cd /root/wcache && tar --exclude='*.cu' --exclude='*.cpp' -cf /root/pack/wcache_new.tar $new_kernels)
  tar -C /root/pack -cf - . | gzip -1 | split -b 15M - $OUT/pack.tgz.part. && rm -rf /root/pack
  ls -la $OUT
fi
