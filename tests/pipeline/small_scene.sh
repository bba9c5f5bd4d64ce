# The small scene the pipeline integration tests run (sourced by kill_resume_test.sh and
# slurm_farm_test.sh): synthetic footage, 160x120, every stage, a PNG beside each EXR, an
# auto-framed camera and visible debris. The camera frames, and the debris simulation starts at,
# the sequence's first frame, so a render resumed or farmed out at frame N matches an
# uninterrupted one (TORNADO_TEST_DEBRIS=0 leaves the debris out).
#
# write_small_scene FILE NAME FRAMES SEED COMPARE_FRAMES [EXTRA_SECTIONS]
#   EXTRA_SECTIONS: more top-level JSON members, each followed by a comma ('"extend": {...},').
write_small_scene() {
  local file=$1 name=$2 frames=$3 seed=$4 compare=$5 extra=${6:-}
  local debris=300 size=8
  [ "${TORNADO_TEST_DEBRIS:-1}" = 0 ] && debris=0 size=1.5
  cat >"$file" <<EOF
{"version": 1, "name": "$name",
 "footage": {"synthetic": {"width": 160, "height": 120, "frames": $frames, "seed": $seed}},
 $extra
 "cache": {"voxel_size_m": 4},
 "render": {"width": 160, "height": 120, "samples": 1, "debris": {"count": $debris, "size_m": $size}, "aovs": {"png": true}},
 "preview": {"aovs": {"png": true}, "width": 160, "height": 120},
 "compare": {"frames": "$compare"}}
EOF
}
