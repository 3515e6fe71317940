#!/bin/bash
# One share of a campaign, as one task of a Slurm job array: task K of N flies every N-th run
# from run K-1 and writes OUT/shards/shard-K-of-N.json (and the logs it keeps). Submitted by
# slurm/submit-campaign, which also queues the merge; by hand:
#
#   sbatch --array=1-8 slurm/campaign-array.sbatch assets/campaigns/capture-robustness.toml out/
#
# FSW_SIM names the fsw-sim binary (default: fsw-sim on PATH); arguments after OUT go to
# `fsw-sim campaign` (e.g. --runs 100, --logs all). The task's CPUs are its parallel runs.
#
# Every task runs with --resume: each finished run is journaled as it ends, so a task that is
# requeued (a node lost, preemption) or run again by hand flies only the runs it has not done,
# and the merge gives the summary of an uninterrupted campaign. Near its time limit Slurm sends
# the task USR1 (--signal, 120 s before); the script passes SIGTERM on to fsw-sim, which keeps
# the finished runs and stops, and then requeues the task, which resumes.
#SBATCH --job-name=fsw-campaign
#SBATCH --cpus-per-task=1
#SBATCH --output=fsw-campaign-%A_%a.out
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --signal=B:USR1@120
set -euo pipefail
campaign=${1:?usage: campaign-array.sbatch CAMPAIGN.toml OUT [fsw-sim campaign options]}
out=${2:?usage: campaign-array.sbatch CAMPAIGN.toml OUT [fsw-sim campaign options]}
shift 2
k=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-1} + 1))
n=${SLURM_ARRAY_TASK_COUNT:?not run as a job array: sbatch --array=1-N}
"${FSW_SIM:-fsw-sim}" campaign "$campaign" --shard "$k/$n" --out "$out" \
    --jobs "${SLURM_CPUS_PER_TASK:-1}" --resume "$@" &
sim=$!
limit=0
trap 'limit=1; kill -TERM "$sim" 2>/dev/null || true' USR1
trap 'kill -TERM "$sim" 2>/dev/null || true' TERM INT HUP
status=0
# `wait` returns early when a trapped signal arrives: wait again until fsw-sim has ended.
while :; do
    wait "$sim" && status=0 || status=$?
    kill -0 "$sim" 2>/dev/null || break
done
if [ "$limit" = 1 ] && [ "$status" -ge 128 ]; then
    echo "time limit near: finished runs kept in $out/shards; requeueing task $k of $n to resume"
    if command -v scontrol >/dev/null && scontrol requeue "${SLURM_JOB_ID:?}"; then
        exit 0
    fi
    echo "could not requeue: run this task again (it resumes)" >&2
fi
exit "$status"
