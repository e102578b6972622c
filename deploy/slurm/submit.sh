#!/usr/bin/env bash
# Usage: deploy/slurm/submit.sh N OUT [bench arguments...]
# Queues N shards of `egoactor bench` as a job array and their merge after all of them:
#   deploy/slurm/submit.sh 8 /scratch/bench-oracle --suite all --policy oracle --runs 3
# A dataset build instead: EGO_COMMAND="data sim" deploy/slurm/submit.sh 8 /scratch/sim \
#   --suite all --episodes 2000
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 N OUT [bench arguments...]" >&2
  exit 2
fi
shards="$1"
out="$2"
shift 2
if ! [[ "$shards" =~ ^[1-9][0-9]*$ ]]; then
  echo "N must be a positive integer, got '$shards'" >&2
  exit 2
fi
here="$(cd "$(dirname "$0")" && pwd)"
export EGO_OUT="$out" EGO_SHARDS="$shards" EGO_BENCH_ARGS="${*:---suite all --policy oracle}"
export EGO_COMMAND="${EGO_COMMAND:-bench}"
array=$(sbatch --parsable --export=ALL --array="0-$((shards - 1))" "$here/bench-shard.sbatch")
sbatch --export=ALL --dependency="afterok:${array%%;*}" "$here/bench-merge.sbatch"
