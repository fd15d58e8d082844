#!/usr/bin/env bash
# Repack a warp-lang wheel as an xz'd tree of site-packages in two parts, for the GPU machine
# whose transfers carry at most 64 MiB each: two calls instead of the three of
# ../shared/tools/warp-wheel-parts (which leaves the wheel in .device-wheels/part0*).
#
#   bash scripts/warp_wheel_xz.sh [WHEEL]       # default: the parts in .device-wheels/
#
# Writes .device-wheels/xz/{p0,p1,SHA} (about 51 MB each for warp-lang 1.20.1; ~4 min on two
# cores). On the GPU machine (run's carry lists the part of each call):
#   1) carry .device-wheels/xz/p0:   mkdir -p $HOME/whl && cp .device-wheels/xz/p0 $HOME/whl/
#   2) carry .device-wheels/xz/p1:   cat $HOME/whl/p0 .device-wheels/xz/p1 > $HOME/w.txz &&
#        echo "$(cat .device-wheels/xz/SHA)  $HOME/w.txz" | sha256sum -c - &&
#        mkdir -p $HOME/site && xz -d -T0 -c $HOME/w.txz | tar -x -C $HOME/site
#      then export PYTHONPATH=$HOME/site:$PWD SITE=$HOME/site
set -euo pipefail
out=.device-wheels/xz
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if [ $# -ge 1 ]; then wheel=$1; else wheel=$tmp/w.whl; cat .device-wheels/part0* > "$wheel"; fi
python3 -m zipfile -e "$wheel" "$tmp/site"
tar -C "$tmp/site" -cf - . | xz -T2 -8 > "$tmp/site.tar.xz"
mkdir -p "$out"
rm -f "$out"/p*
split -n 2 -d -a 1 "$tmp/site.tar.xz" "$out/p"
sha256sum "$tmp/site.tar.xz" | cut -c1-64 > "$out/SHA"
ls -l "$out"
