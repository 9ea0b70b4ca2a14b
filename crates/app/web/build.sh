#!/usr/bin/env bash
# Builds the web page into target/web (index.html, the .wasm and its
# JavaScript, the built-in model in f16 and the dog): a static site any file
# server can host. Installs what it needs: the wasm32 target and the
# wasm-bindgen-cli matching the wasm-bindgen crate of Cargo.lock.
#
#   bash crates/app/web/build.sh          # build target/web
#   bash crates/app/web/build.sh serve    # build, then serve it on http://localhost:8080
set -euo pipefail
cd "$(dirname "$0")/../../.."
root="$PWD"
out="$root/target/web"

rustup target add wasm32-unknown-unknown >/dev/null
version="$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)"
if ! wasm-bindgen --version 2>/dev/null | grep -qx "wasm-bindgen $version"; then
  echo "installing wasm-bindgen-cli $version"
  cargo install wasm-bindgen-cli --version "$version"
fi

# SIMD128: the network's kernel for the web (mann-core, tested by .ci/wasm-tests).
CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUSTFLAGS="-C target-feature=+simd128" \
  cargo build --release -p app --target wasm32-unknown-unknown
# The model in f16 (half the download) with the host's own `mann`.
cargo build --release -p cli

staging="$(mktemp -d "$root/target/web.XXXXXX")"
trap 'rm -rf "$staging"' EXIT
wasm-bindgen --target web --no-typescript --remove-name-section --remove-producers-section \
  --out-dir "$staging" --out-name mann-demo \
  target/wasm32-unknown-unknown/release/mann-demo.wasm
mkdir -p "$staging/assets"
target/release/mann convert --precision f16 -o "$staging/assets/dog.safetensors"
cp assets/dog.glb "$staging/assets/dog.glb"
cp crates/app/web/index.html "$staging/index.html"
# Whole or not at all: an interrupted build leaves the last site as it was.
rm -rf "$out"
mv "$staging" "$out"
trap - EXIT
du -b "$out"/mann-demo_bg.wasm "$out"/mann-demo.js "$out"/assets/* | awk '{ printf "%10d  %s\n", $1, $2 }'

if [[ "${1:-}" == serve ]]; then
  echo "serving $out on http://localhost:8080"
  exec python3 -m http.server --directory "$out" 8080
fi
