#!/usr/bin/env bash
# A small sharded sweep through GNU parallel must merge to the unsharded sweep, byte
# for byte (runs.csv, summary.json, scenario.json). Called from .ci/run.
# Usage: .ci/parallel-shards.sh [path/to/slipwatch]   (default: cargo's release build)
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v parallel >/dev/null 2>&1; then
  echo "GNU parallel not found: installing it" >&2
  if [ "$(id -u)" -eq 0 ]; then sudo=""; else sudo="sudo"; fi
  $sudo apt-get update -qq && $sudo apt-get install -y -qq parallel >/dev/null
fi
parallel --version | head -n 1

bin=${1:-}
if [ -z "$bin" ]; then
  cargo build --release --locked --quiet
  bin=target/release/slipwatch
fi
bin=$(realpath "$bin")

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The default scenario, shortened, with a two-point grid so grid columns are checked too.
sed -e "s|\"shelves.yaml\"|\"$PWD/maps/shelves.yaml\"|" \
    -e "s|\"spill.toml\"|\"$PWD/maps/spill.toml\"|" \
    -e 's|^duration = 60.0|duration = 20.0|' \
    -e 's|^onset = \[5.0, 25.0\]|onset = [5.0, 12.0]\nfault_free_fraction = 0.25|' \
    maps/default.toml > "$work/scenario.toml"
printf '\n[sweep.grid]\n"filter.particles" = [100, 1000]\n' >> "$work/scenario.toml"

runs=6 shards=4
"$bin" sweep "$work/scenario.toml" --runs $runs --jobs 2 -o "$work/whole" >/dev/null
parallel --halt now,fail=1 -j 2 \
  "$bin" sweep "$work/scenario.toml" --runs $runs --jobs 1 --shard {}/$shards -o "$work/shard-{}" \
  ">/dev/null" ::: $(seq 1 $shards)
"$bin" sweep merge "$work"/shard-* -o "$work/merged" >/dev/null
for f in runs.csv summary.json scenario.json grid.csv; do
  cmp "$work/whole/$f" "$work/merged/$f"
done
echo "GNU parallel: $shards shards merged to the unsharded sweep, byte for byte"
