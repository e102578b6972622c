#!/usr/bin/env bash
# Joins the shard folders of deploy/slurm/bench-shard.sbatch into $EGO_OUT/merged.
#SBATCH --job-name=egoactor-bench-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:20:00
#SBATCH --output=egoactor-bench-merge-%j.out
set -euo pipefail
: "${EGO_OUT:?set EGO_OUT to the output folder of the benchmark}"
: "${EGO_SHARDS:?set EGO_SHARDS to the number of shards}"
EGOACTOR="${EGOACTOR:-egoactor}"
dirs=()
for ((i = 0; i < EGO_SHARDS; i++)); do
  dirs+=("$EGO_OUT/shard-$i")
done
"$EGOACTOR" bench merge "${dirs[@]}" --out "$EGO_OUT/merged"
