#!/bin/bash
# One array task of a dataset build split over machines: task i of n builds the scenes k
# with k % n == i (`datagen build --shard-index i --shard-count n`) into the shared --out.
# A task that is preempted, requeued or resubmitted resumes: finished scenes are kept, the
# interrupted one is rendered again from the start (scene k depends on (seed, k) only).
# Submit with submit.sh, which sets the P2R_* variables and the array's size.
#SBATCH --job-name=p2r-build
#SBATCH --cpus-per-task=16
#SBATCH --mem=12G
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=p2r-build-%A_%a.log
set -euo pipefail
: "${P2R_REPO:?the photo2relief checkout on shared storage}" "${P2R_OUT:?the dataset folder on shared storage}"
: "${P2R_SCENES:?the number of scenes}" "${P2R_TASKS:?the array size}"
cd "$P2R_REPO"
# Cycles renders with every core Slurm gave the task (bpy reads the thread count itself).
export OMP_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}"
# anny's cache and the HDRIs live in the checkout's .cache (shared storage): no task fetches.
# shellcheck disable=SC2086  # P2R_BUILD_ARGS is a list of options
exec "${P2R_VENV:-$P2R_REPO/.venv}/bin/datagen" build --scenes "$P2R_SCENES" --out "$P2R_OUT" \
    --recipe "${P2R_RECIPE:-default}" --seed "${P2R_SEED:-0}" \
    --shard-index "$SLURM_ARRAY_TASK_ID" --shard-count "$P2R_TASKS" --quiet ${P2R_BUILD_ARGS:-}
