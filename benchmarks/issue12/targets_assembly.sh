#!/bin/bash
# Issue 12: the estimated-path targets (docs/results/force_estimated_path.md, "Where issue 12 stands").
# Usage: benchmarks/issue12/targets_assembly.sh CLONE scratch123|saved|true   (CLONE: a git clone whose src/ is
# imported, e.g. the repository itself; OUT: output folder, default runs/i12s12; the saved ensembles are those runs' folders)
set -e
SNAP=$1; cd "$(dirname "$0")/../.."
export PYTHONPATH=$SNAP/src OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
MC="nice -n 5 .venv/bin/myocollab"
DEV="--trials 30 --controllers ADC,proposed --descent-deadband 3 --deadband-down 2.5 --deadband-in-training"
fm() {  # the saved three-seed ensemble of participant $2 under calibration folder $1
  echo "--force-model $1/participant_$2/model,$1/participant_$2/model_seed1,$1/participant_$2/model_seed2"; }
O=${OUT:-runs/i12s12}
case $2 in
scratch123)   # the command a user runs: calibrates participants 1-3 from scratch (seeds 0,1,2 + 10 rehearsal trials)
  $MC assembly compare --out $O/scratch_123_damp025 --force-path estimated --participants 3 $DEV \
      --calibration-seeds 3 --rehearsal-trials 10 --policy-damping 0.25 ;;
saved)
  C=runs/i12s11/p789_damp025/calibration
  $MC assembly compare --out $O/final_789_damp025 --force-path estimated --participants 7,8,9 $DEV --policy-damping 0.25 \
      $(fm $C 7) $(fm $C 8) $(fm $C 9)
  $MC assembly compare --out $O/final_789_damp1 --force-path estimated --participants 7,8,9 $DEV --policy-damping 1 \
      $(fm $C 7) $(fm $C 8) $(fm $C 9)
  C=runs/i12s7/table5_est_reh10/calibration
  $MC assembly compare --out $O/final_123_damp1 --force-path estimated --participants 3 $DEV --policy-damping 1 \
      $(fm $C 1) $(fm $C 2) $(fm $C 3)
  $MC assembly compare --out $O/final_myoarm1_damp025 --arm myoarm --force-path estimated --participants 1 $DEV --policy-damping 0.25 \
      $(fm runs/i12s7/myoarm_est_reh10/calibration 1)
  C=runs/i12s11/myoarm23_damp025/calibration
  $MC assembly compare --out $O/final_myoarm23_damp025 --arm myoarm --force-path estimated --participants 2,3 $DEV --policy-damping 0.25 \
      $(fm $C 2) $(fm $C 3)
  C=runs/i12s11/myoarm456_reh10/calibration
  $MC assembly compare --out $O/final_myoarm456_damp025 --arm myoarm --force-path estimated --participants 4,5,6 $DEV --policy-damping 0.25 \
      $(fm $C 4) $(fm $C 5) $(fm $C 6) ;;
true)
  $MC assembly compare --out $O/true_123_damp025 --force-path true --participants 3 $DEV --policy-damping 0.25
  $MC assembly compare --out $O/true_myoarm123_damp025 --arm myoarm --force-path true --participants 3 $DEV --policy-damping 0.25 ;;
esac
