#!/usr/bin/env bash
# Re-split ../shared/device/prepare.sh's staging (.devwheels/p1..pN, parts of 57 MB) into parts of at most
# $1 bytes (default 48 MB), with the same stage.sh per part. Why: a call carries at most 64 MiB, the working tree
# included, and since the shipped checkpoints the tree (~10.6 MB) and a 57 MB part no longer fit together.
# Run from the project root after prepare.sh; prints the new part count.
set -euo pipefail
SIZE=${1:-48000000}
cd "$(git rev-parse --show-toplevel)"
template=.devwheels/p1/stage.sh
[ -f "$template" ] || { echo "no .devwheels/p1/stage.sh: run ../shared/device/prepare.sh first" >&2; exit 1; }
old_n=$(ls -d .devwheels/p[0-9]* | wc -l)
tmp=.devwheels/resplit; rm -rf "$tmp"; mkdir -p "$tmp"
cp "$template" "$tmp/stage.template"
for i in $(seq 1 "$old_n"); do cat .devwheels/p$i/part.*; done | split -b "$SIZE" -d -a 2 - "$tmp/part."  # part.00, part.01, ...: stage.sh sorts them numerically
rm -rf .devwheels/p[0-9]*
n=$(ls "$tmp"/part.* | wc -l)
for i in $(seq 1 "$n"); do
  d=.devwheels/p$i; mkdir -p "$d"; mv "$tmp/part.$(printf %02d $((i - 1)))" "$d/"
  # the template is part 1 of old_n: its part number, the count it waits for and its folder become this part's
  sed -e "s/part 1 of $old_n/part $i of $n/" -e "s/-lt $old_n/-lt $n/" -e "s/all $old_n parts/all $n parts/" \
      -e "s#\.devwheels/p1/#.devwheels/p$i/#" -e "s/staged part 1 of $old_n/staged part $i of $n/" \
      "$tmp/stage.template" > "$d/stage.sh"
done
rm -rf "$tmp"
echo "$n parts of at most $SIZE bytes under .devwheels/p1..p$n"
