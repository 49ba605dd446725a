#!/bin/sh
# What a triangle-mesh wall costs: examples/block_settle.toml (32 000 spheres settling in a
# box) with its floor replaced by a mesh of 2·N² triangles (N = 10 and 100: 200 and 20 000
# triangles, cells of 2 and 0.2 mm under spheres of 1 mm), against the plain box, 1000
# steps each, alternated twice. Prints each run's wall time and particle-steps/s.
# Run from the repository's root after `cargo build --release` (needs awk).
set -e
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
for n in 10 100; do
    awk -v n="$n" 'BEGIN {
        h = 0.02 / n; print "solid floor"
        for (i = 0; i < n; i++) for (j = 0; j < n; j++) {
            x0 = i * h; y0 = j * h; x1 = x0 + h; y1 = y0 + h
            printf "facet normal 0 0 1\nouter loop\nvertex %.9g %.9g 0\nvertex %.9g %.9g 0\nvertex %.9g %.9g 0\nendloop\nendfacet\n", x0, y0, x1, y0, x1, y1
            printf "facet normal 0 0 1\nouter loop\nvertex %.9g %.9g 0\nvertex %.9g %.9g 0\nvertex %.9g %.9g 0\nendloop\nendfacet\n", x0, y0, x1, y1, x0, y1
        }
        print "endsolid floor" }' > "$dir/floor$n.stl"
    # The box's floor goes 1 mm down; the mesh at z = 0 carries the spheres.
    awk -v mesh="floor$n.stl" '
        /^name = "container"/ { print "name = \"floor\"\ntype = \"mesh\"\nfile = \"" mesh "\"\n\n[[walls]]" }
        /^type = "box"/ { box = 1 }
        box && /^min = / { print "min = [0.0, 0.0, -0.001]"; box = 0; next }
        { print }' examples/block_settle.toml > "$dir/mesh$n.toml"
done
cp examples/block_settle.toml "$dir/plane.toml"
for round in 1 2; do
    for s in plane mesh10 mesh100; do
        printf '%-8s ' "$s"
        target/release/grainflow run "$dir/$s.toml" --no-output --set time.steps=1000 |
            grep '^wall' | cut -d';' -f1
    done
done
