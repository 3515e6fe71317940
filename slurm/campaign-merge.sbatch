#!/bin/bash
# The merge of a campaign's shards into OUT/summary.json, summary.csv and report.html, queued
# by slurm/submit-campaign with --dependency=afterok on the array: it runs once every share
# has finished well.
#SBATCH --job-name=fsw-campaign-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=fsw-campaign-merge-%j.out
set -euo pipefail
out=${1:?usage: campaign-merge.sbatch OUT}
exec "${FSW_SIM:-fsw-sim}" campaign merge "$out"
