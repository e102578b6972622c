#!/usr/bin/env bash
# Joins the shard folders of deploy/slurm/bench-shard.sbatch into $EGO_OUT/merged:
# `egoactor bench merge`, or `egoactor data merge` when EGO_COMMAND is a dataset builder.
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
case "${EGO_COMMAND:-bench}" in
  data*) merge=(data merge) ;;
  *) merge=(bench merge) ;;
esac
"$EGOACTOR" "${merge[@]}" "${dirs[@]}" --out "$EGO_OUT/merged"
