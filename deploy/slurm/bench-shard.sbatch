#!/usr/bin/env bash
# One shard of `egoactor bench` (or of a dataset build: EGO_COMMAND="data sim") per task
# of a Slurm job array: task i of N writes $EGO_OUT/shard-i (`--shard auto` reads
# SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT). Submit with deploy/slurm/submit.sh,
# which also queues the merge after every shard.
#SBATCH --job-name=egoactor-bench
#SBATCH --cpus-per-task=4
#SBATCH --time=02:00:00
#SBATCH --output=egoactor-bench-%A_%a.out
set -euo pipefail
: "${EGO_OUT:?set EGO_OUT to the output folder of the benchmark}"
EGOACTOR="${EGOACTOR:-egoactor}"
# EGO_COMMAND: `bench` (default) or a dataset builder, e.g. `data sim`; EGO_BENCH_ARGS:
# its arguments, the same for every shard.
# shellcheck disable=SC2086
"$EGOACTOR" ${EGO_COMMAND:-bench} ${EGO_BENCH_ARGS:---suite all --policy oracle} \
  --shard auto --out "$EGO_OUT/shard-$SLURM_ARRAY_TASK_ID"
