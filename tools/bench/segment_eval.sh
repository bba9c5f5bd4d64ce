#!/usr/bin/env bash
# The segmentation against the hand-checked evaluation set (tests/data/masks/<clip stem>/): each
# clip of the set that is in FOOTAGE_DIR is segmented whole (`tornadovdb segment CLIP --out TMP`,
# the defaults, as `run` and `fit` segment it) and each checked frame's silhouette is compared
# with its mask by tornadovdb_mask_iou: IoU, foot error (|our lowest funnel row - the mask's|)
# and top error (the same for the first row), in working pixels. Per clip the min and median
# IoU, then one line over every checked frame. Clips not in FOOTAGE_DIR are skipped, saying so.
#
# usage: tools/bench/segment_eval.sh [BUILD=build] [FOOTAGE_DIR=../shared/footage]
# env:   TORNADOVDB=path (default BUILD/tornadovdb)  WORK=folder (kept; default a temp folder, removed)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
BUILD="${1:-$ROOT/build}"
FOOTAGE="${2:-$ROOT/../shared/footage}"
TV="${TORNADOVDB:-$BUILD/tornadovdb}"
IOU="$BUILD/tornadovdb_mask_iou"
MASKS="$ROOT/tests/data/masks"
for f in "$TV" "$IOU"; do
    [ -x "$f" ] || { echo "segment_eval: build tornadovdb and tornadovdb_mask_iou (TORNADO_BUILD_BENCH=ON) first ($f missing)" >&2; exit 2; }
done
[ -d "$MASKS" ] || { echo "segment_eval: no evaluation set at $MASKS" >&2; exit 2; }
if [ -n "${WORK:-}" ]; then
    mkdir -p "$WORK"
else
    WORK="$(mktemp -d "${TMPDIR:-/tmp}/tornadovdb_segeval.XXXXXX")"
    trap 'rm -rf "$WORK"' EXIT
fi
if [ ! -d "$FOOTAGE" ]; then
    echo "segment_eval: footage folder $FOOTAGE not found: nothing to evaluate (skipped)"
    exit 0
fi

all=()      # every checked frame's IoU
allFoot=()  # and foot error
clips=0
for dir in "$MASKS"/*/; do
    [ -f "$dir/masks.json" ] || continue
    stem="$(basename "$dir")"
    clip="$FOOTAGE/$stem.mp4"
    if [ ! -f "$clip" ]; then
        echo "segment_eval: $stem: clip $clip not found (skipped)"
        continue
    fi
    out="$WORK/$stem"
    rc=0
    "$TV" segment "$clip" --out "$out" > "$WORK/$stem.log" 2>&1 || rc=$?
    if [ "$rc" -ne 0 ]; then
        echo "segment_eval: $stem: tornadovdb segment failed (exit $rc); its output:" >&2
        cat "$WORK/$stem.log" >&2
        exit 1
    fi
    clips=$((clips + 1))
    echo
    echo "## $stem"
    echo
    echo "| frame | IoU | foot ours | foot mask | foot error | top ours | top mask | top error |"
    echo "|---:|---:|---:|---:|---:|---:|---:|---:|"
    ious=()
    for mask in "$dir"mask.*.png; do
        num="$(basename "$mask" .png)"
        num="${num#mask.}"
        frame=$((10#$num))
        sil="$out/silhouette.$num.png"
        if [ ! -f "$sil" ]; then
            echo "| $frame | (no silhouette written) | | | | | | |"
            ious+=(0)
            all+=(0)
            continue
        fi
        line="$("$IOU" "$sil" "$mask")"
        eval "$line"  # iou= ours_top= ours_foot= truth_top= truth_foot=
        if [ "$ours_foot" -lt 0 ]; then
            fe="empty"; te="empty"
        else
            fe=$((ours_foot > truth_foot ? ours_foot - truth_foot : truth_foot - ours_foot))
            te=$((ours_top > truth_top ? ours_top - truth_top : truth_top - ours_top))
            allFoot+=("$fe")
        fi
        echo "| $frame | $iou | $ours_foot | $truth_foot | $fe | $ours_top | $truth_top | $te |"
        ious+=("$iou")
        all+=("$iou")
    done
    printf '%s\n' "${ious[@]}" | sort -g | awk -v stem="$stem" '{v[NR]=$1} END {
        m = NR % 2 ? v[(NR+1)/2] : (v[NR/2] + v[NR/2+1]) / 2
        printf "\n%s: %d frames, IoU min %.4f median %.4f\n", stem, NR, v[1], m }'
done
echo
if [ "$clips" -eq 0 ]; then
    echo "segment_eval: none of the evaluation set's clips is in $FOOTAGE (skipped)"
    exit 0
fi
printf '%s\n' "${all[@]}" | sort -g | awk -v clips="$clips" -v feet="${allFoot[*]}" '{v[NR]=$1; s+=$1} END {
    n = split(feet, f, " "); within = 0; for (i = 1; i <= n; ++i) within += f[i] <= 3
    m = NR % 2 ? v[(NR+1)/2] : (v[NR/2] + v[NR/2+1]) / 2
    printf "total: %d clips, %d frames, IoU min %.4f median %.4f mean %.4f; %d of %d frames >= 0.90; foot within 3 px on %d of %d\n",
           clips, NR, v[1], m, s / NR, ge, NR, within, NR }
    { ge += $1 >= 0.90 }'
