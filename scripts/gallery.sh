#!/bin/sh
# Regenerates the pattern gallery of docs/textures.md: one picture per pattern, the shipped
# 20 mm cube (fixtures/cube20_grid.stl) textured by `solidtex texture` with the pattern's
# automatic parameters (FFF profile), rendered by `solidtex preview` into docs/img/.
#
#   sh scripts/gallery.sh            (from the repository root; builds the release binary)
#
# Pictures are 600 x 450 (iso view, shaded) to keep the repository small.
set -eu
cd "$(dirname "$0")/.."
cargo build --release --quiet
BIN="${CARGO_TARGET_DIR:-target}/release/solidtex"
FIXTURE=fixtures/cube20_grid.stl
OUT=docs/img
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
mkdir -p "$OUT"

# name | arguments of `solidtex texture`
while IFS='|' read -r name args; do
    [ -z "$name" ] && continue
    echo "== $name: solidtex texture $FIXTURE $args"
    # shellcheck disable=SC2086 # $args is a list of flags
    "$BIN" texture "$FIXTURE" -o "$TMP/$name.stl" $args -q
    "$BIN" preview "$TMP/$name.stl" -o "$OUT/pattern_$name.png" --size 600x450
done <<'LIST'
scales|--pattern scales --size 3 --height 0.6
dots|--pattern dots --size 4 --height 0.5
dimples|--pattern dimples --size 5 --depth 0.5
wood|--pattern wood --size 3 --depth 0.4 -p turbulence=0.3
marble|--pattern marble --size 4 --depth 0.5 -p pitch=20 -p yaw=30
noise|--pattern noise --size 4 --height 0.8
knurl|--pattern knurl --size 2 --depth 0.4
cells|--pattern cells --size 4 --depth 0.4
LIST
ls -l "$OUT"/pattern_*.png
