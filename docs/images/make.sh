#!/usr/bin/env bash
# How the README's screenshots are made (a development aid, not run by the tests):
# testbed run writes the recordings, ../shared/tools/rrd-screenshot renders them in the stock
# Rerun 0.36.3 web viewer (headless Chromium), ImageMagick shrinks them for the README.
set -euo pipefail
cd "$(dirname "$0")"
for phase in mid-stance swing; do
  ../../target/debug/testbed run --scenario "$phase.toml" --record "/tmp/$phase.rrd"
  ../../../shared/tools/rrd-screenshot "/tmp/$phase.rrd" "/tmp/$phase-full.png" --wait 45
  convert "/tmp/$phase-full.png" -resize 1280x -quality 85 "$phase.jpg"
done
