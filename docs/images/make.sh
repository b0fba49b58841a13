#!/usr/bin/env bash
# How the README's screenshots are made (a development aid, not run by the tests):
# testbed run writes the recordings, ../shared/tools/rrd-screenshot renders them in the stock
# Rerun 0.36.3 web viewer (headless Chromium), Pillow (pip install pillow) shrinks them for
# the README.
set -euo pipefail
cd "$(dirname "$0")"
for phase in mid-stance swing; do
  ../../target/debug/testbed run --scenario "$phase.toml" --record "/tmp/$phase.rrd"
  ../../../shared/tools/rrd-screenshot "/tmp/$phase.rrd" "/tmp/$phase-full.png" --wait 45
  python3 -c "from PIL import Image; im = Image.open('/tmp/$phase-full.png').convert('RGB'); w, h = im.size; im.resize((1280, round(h * 1280 / w)), Image.LANCZOS).save('$phase.jpg', quality=85)"
done
