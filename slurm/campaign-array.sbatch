#!/bin/bash
# One share of a campaign, as one task of a Slurm job array: task K of N flies every N-th run
# from run K-1 and writes OUT/shards/shard-K-of-N.json (and the logs it keeps). Submitted by
# slurm/submit-campaign, which also queues the merge; by hand:
#
#   sbatch --array=1-8 slurm/campaign-array.sbatch assets/campaigns/capture-robustness.toml out/
#
# FSW_SIM names the fsw-sim binary (default: fsw-sim on PATH); arguments after OUT go to
# `fsw-sim campaign` (e.g. --runs 100, --logs all). The task's CPUs are its parallel runs.
#SBATCH --job-name=fsw-campaign
#SBATCH --cpus-per-task=1
#SBATCH --output=fsw-campaign-%A_%a.out
set -euo pipefail
campaign=${1:?usage: campaign-array.sbatch CAMPAIGN.toml OUT [fsw-sim campaign options]}
out=${2:?usage: campaign-array.sbatch CAMPAIGN.toml OUT [fsw-sim campaign options]}
shift 2
k=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-1} + 1))
n=${SLURM_ARRAY_TASK_COUNT:?not run as a job array: sbatch --array=1-N}
exec "${FSW_SIM:-fsw-sim}" campaign "$campaign" --shard "$k/$n" --out "$out" \
    --jobs "${SLURM_CPUS_PER_TASK:-1}" "$@"
