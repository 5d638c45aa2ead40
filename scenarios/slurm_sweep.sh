#!/usr/bin/env bash
# Spread a flexarm sweep over a Slurm array: each task runs one shard, then one job merges.
#   sbatch scenarios/slurm_sweep.sh                                    # 16 shards
#   sbatch --dependency=afterok:<jobid> --wrap \
#     'flexarm merge out/mc/shard-* --out out/mc/merged'               # after all shards
# Each point's seed depends only on the sweep seed and its index, so the merged sweep.csv is
# byte for byte the one a single `flexarm sweep` would write.
#SBATCH --job-name=flexarm-sweep
#SBATCH --array=0-15
#SBATCH --cpus-per-task=4
#SBATCH --time=00:30:00
#SBATCH --output=out/mc/slurm-%A_%a.log
set -euo pipefail
SWEEP=${SWEEP:-scenarios/monte_carlo.toml}
OUT=${OUT:-out/mc}
flexarm sweep "$SWEEP" \
  --shard "$((SLURM_ARRAY_TASK_ID + 1))/$SLURM_ARRAY_TASK_COUNT" \
  --jobs "${SLURM_CPUS_PER_TASK:-1}" \
  --out "$OUT/shard-$SLURM_ARRAY_TASK_ID" --force
