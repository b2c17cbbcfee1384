#!/usr/bin/env bash
# Renders the README's gallery of Sadeghi's six fabrics: the drape under both bundled maps by
# the SG method at the defaults (10 fitted lobes, the map's sources as spot lights, the
# fabrics' own tangent samples), 160x160, into docs/images/fabrics/.
# Needs a built binary: SGCLOTH=path/to/sgcloth (default: cargo run).
set -euo pipefail
cd "$(dirname "$0")/.."
export VK_DRIVER_FILES=${VK_DRIVER_FILES:-/usr/share/vulkan/icd.d/lvp_icd.x86_64.json}
run() { if [ -n "${SGCLOTH:-}" ]; then "$SGCLOTH" "$@"; else cargo run --release -q -- "$@"; fi; }
out=docs/images/fabrics
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$out"
for map in sunrise studio; do
  for fabric in linen-plain silk-crepe satin-charmeuse satin-back silk-shot velvet; do
    run render --env "assets/envmaps/$map.exr" --shape drape --size 160x160 \
      --fabric "sadeghi-$fabric" --out "$tmp/$fabric-$map.exr" >/dev/null
    cp "$tmp/$fabric-$map.png" "$out/$fabric-$map.png"
  done
done
