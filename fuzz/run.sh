#!/usr/bin/env bash
# Usage: run.sh TARGET|all SECONDS — builds the fuzz targets with libFuzzer's
# coverage instrumentation on stable Rust and fuzzes each for SECONDS.
set -euo pipefail
cd "$(dirname "$0")"
export RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing -Cdebug-assertions -Coverflow-checks"
targets=(bvh rig_map model_file ai4animation raw_rows script labels_csv gltf manifest checkpoint)
[ "$1" = all ] || targets=("$1")
secs=${2:-60}
if [[ " ${targets[*]} " == *" gltf "* ]]; then features=(--features gltf); else features=(); fi
# An explicit --target keeps RUSTFLAGS off build scripts and proc macros (as cargo-fuzz does).
triple=$(rustc -vV | sed -n 's/^host: //p')
nice -n 19 cargo build --release --target "$triple" --bins "${features[@]}"
bin=target/$triple/release
for t in "${targets[@]}"; do
  mkdir -p "corpus/$t" "artifacts/$t"
  echo "== $t: $secs s"
  nice -n 19 "$bin/$t" "corpus/$t" -max_total_time="$secs" -rss_limit_mb=1536 -timeout=10 \
    -max_len=1048576 -artifact_prefix="artifacts/$t/" -print_final_stats=1 2>&1 | tail -25
done
