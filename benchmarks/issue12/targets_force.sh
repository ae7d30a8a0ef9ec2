#!/bin/bash
# Issue 12: the force-model targets (docs/results/force_compare_task.md; data from make_data.py and reference_block.py).
# Usage: benchmarks/issue12/targets_force.sh CLONE task|heldout   (CLONE: a git clone whose src/ is imported; OUT: output folder)
set -e
SNAP=$1; cd "$(dirname "$0")/../.."
export PYTHONPATH=$SNAP/src OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
MC="nice -n 5 .venv/bin/myocollab"
case $2 in
task)
  D=runs/i12/light_p1
  $MC force compare --train $D/ws_s1_600s.npz --test $D/ws_s2_120s.npz \
    $(for i in 00 01 02 03 04 05 06 07 08 09; do echo --task-trials $D/task_trial_$i.npz; done) --skip-s 2 \
    --seeds 3 --out ${OUT:-runs/i12s12}/force_cmp_light ;;
heldout)
  D=runs/i12rr/light_p1
  $MC force compare --train $D/ref_ws_s1_600s.npz --test $D/ref_ws_s2_120s.npz --rereference-s 24 --seeds 3 \
    --models aga-tgnn,fos,lstm,deep-lstm,ridge --out ${OUT:-runs/i12s12}/cmp_p1
  $MC force compare --train $D/ref_ws_s1_600s.npz --test $D/ref_ws_s2_120s.npz --rereference-s 24 --seeds 3 \
    --models aga-tgnn-literal,fixed-tgnn,lstm-only --out ${OUT:-runs/i12s12}/cmp_p1_t2 ;;
esac
