#!/bin/bash
# relief-train on several machines: one torchrun per node (srun), its processes joined by
# torchrun's c10d rendezvous on the first node; DDP over gloo on CPUs, nccl on GPUs. The run
# resumes from its last checkpoint when requeued (--resume); give the data and the run
# folder on shared storage.
#   sbatch --nodes 4 --export=ALL,P2R_REPO=...,P2R_DATA=...,P2R_RUN=... train.sbatch [relief-train options]
#SBATCH --job-name=p2r-train
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task=16
#SBATCH --mem=24G
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=p2r-train-%j.log
set -euo pipefail
: "${P2R_REPO:?}" "${P2R_DATA:?the shard folder}" "${P2R_RUN:?the run folder}"
cd "$P2R_REPO"
venv="${P2R_VENV:-$P2R_REPO/.venv}"
head=$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)
resume=()
[ -e "$P2R_RUN/config.json" ] && resume=(--resume)  # a requeued or resubmitted run goes on
srun --kill-on-bad-exit=1 "$venv/bin/torchrun" --nnodes "$SLURM_JOB_NUM_NODES" \
    --nproc-per-node "${P2R_PROCS_PER_NODE:-1}" --rdzv-id "$SLURM_JOB_ID" --rdzv-backend c10d \
    --rdzv-endpoint "$head:${P2R_PORT:-29500}" \
    "$venv/bin/relief-train" "$P2R_DATA" --out "$P2R_RUN" "${resume[@]}" "$@"
