#!/usr/bin/env bash
# test_merge.sh SNELL EXR_PROBE SCENES_DIR — partial renders without MPI, as a batch scheduler
# makes them: pieces rendered with --sample-offset merge into the image one render of all their
# samples gives (up to float rounding of the stored means), in any order and with gaps filled
# later; `snell merge` refuses other scenes, sizes, seeds, precisions and overlapping samples
# with one-line messages naming the file, exit 1, and no output.
scenes=$(realpath "$3")
. "$(dirname "$0")/preamble.sh"

scene="$scenes/cornell.json"
r() { "$snell" render "$scene" -q --width 24 --height 18 "$@"; }

# ---- pieces merge into the whole
r --spp 16 -o whole.exr
r --spp 8 -o a.exr
r --spp 8 --sample-offset 8 -o b.exr
"$probe" b.exr | grep -q "spp=8 " && pass || fail "b.exr header: $("$probe" b.exr)"
check "merge halves" 0 "merged 2 images: 16 spp at 24x18, samples 0..15" "$snell" merge a.exr b.exr -o m.exr
# the merged image holds the same samples: equal up to the rounding of the stored float means
within m.exr whole.exr 1e-5
"$probe" m.exr | grep -q "width=24 height=18 spp=16 seed=0" && pass || fail "merged header: $("$probe" m.exr)"
# issue 14: the moments merge, so the merged image states the error one render of all the samples
# does (its variance layer and estimates, up to the float rounding of the stored means and variances);
# under sobol (merge_cli_sobol) the two replicates' means merge instead, from each part's odd.R/G/B
est_of() { "$probe" "$1" | sed -n 's/.*variance=\([^ ]*\) est_rmse=\([^ ]*\) est_relmse=\(.*\)$/\1 \2 \3/p'; }
read -r wv we wr <<< "$(est_of whole.exr)"
read -r mv me mr <<< "$(est_of m.exr)"
echo "whole: variance $wv, est. RMSE $we, relMSE $wr; merged: $mv, $me, $mr"
if [ -n "$wv" ] && [ -n "$mv" ] && awk -v a="$wv $we $wr" -v b="$mv $me $mr" 'BEGIN { split(a, x); split(b, y);
    for (i = 1; i <= 3; ++i) if (!(x[i] > 0) || (x[i] - y[i]) / x[i] > 1e-4 || (y[i] - x[i]) / x[i] > 1e-4) exit 1 }'
then pass; else fail "merged estimate differs from one render's: $("$probe" m.exr) vs $("$probe" whole.exr)"; fi
# an input without its variance layer (1 spp has none; older files none at all): merged without an estimate
r --spp 1 --sample-offset 16 -o one.exr
"$probe" one.exr | grep -q "variance=none est=none" && pass || fail "1 spp: $("$probe" one.exr)"
why="an input has no variance layer" # under sobol (issue 27) the layers its estimate needs
[ "${SN_TEST_SAMPLER:-}" = sobol ] && why="a sobol input has no variance and odd.R/G/B layers"
check "merge without a variance layer" 0 "no estimate: $why" "$snell" merge m.exr one.exr -o mv.exr
"$probe" mv.exr | grep -q "variance=none est=none" && pass || fail "merged with 1 spp: $("$probe" mv.exr)"
# three pieces, out of order, the middle one last: the gap then closes
r --spp 5 -o p0.exr
r --spp 4 --sample-offset 5 -o p1.exr
r --spp 7 --sample-offset 9 -o p2.exr
check "merge with a gap" 0 "and 1 more disjoint ranges" "$snell" merge p2.exr p0.exr -o gap.exr
check "fill the gap" 0 "samples 0..15 ->" "$snell" merge gap.exr p1.exr -o filled.exr
within filled.exr whole.exr 1e-5
check "merge --png" 0 "" "$snell" merge a.exr b.exr -o m2.exr --png m2.png -q
[ -s m2.png ] && [ ! -s out.txt ] && [ ! -s err.txt ] && pass || fail "merge --png -q: $(ls; cat err.txt)"

# ---- refusals: one line naming the file, exit 1, nothing written; sample ranges read FIRST..LAST,
# both included, as in --help (K..K+spp-1)
sed 's/"fov": 39/"fov": 40/' "$scene" > other.json
cmp -s "$scene" other.json && fail "other.json is not another scene"
"$snell" render other.json -q --width 24 --height 18 --spp 4 --sample-offset 100 -o other.exr
r --spp 4 --sample-offset 100 --width 12 -o small.exr
r --spp 4 --sample-offset 100 --seed 5 -o seed.exr
r --spp 4 --sample-offset 100 --precision double -o double.exr
r --spp 4 --sample-offset 6 -o overlap.exr
r --spp 4 --sample-offset 100 --integrator path -o path.exr
r --spp 4 --sample-offset 100 --max-depth 5 -o depth.exr
echo "not an image" > text.exr
refuse() { # NAME PATTERN FILES...
    local name=$1 pat=$2
    shift 2
    rm -f refused.exr
    check "$name" 1 "$pat" "$snell" merge "$@" -o refused.exr
    [ "$(wc -l < err.txt)" -eq 1 ] && pass || fail "$name: not one line: $(cat err.txt)"
    [ ! -e refused.exr ] && ! ls refused.exr.* > /dev/null 2>&1 && pass || fail "$name: wrote an output"
}
refuse "overlap" "overlap.exr: its samples 6..9 overlap a.exr's samples 0..7" a.exr overlap.exr
refuse "itself" "a.exr: its samples 0..7 overlap a.exr's samples 0..7" a.exr a.exr
refuse "merged overlap" "b.exr: its samples 8..15 overlap m.exr's samples 0..15" m.exr b.exr
refuse "size" "small.exr: its size is 12x18, a.exr's is 24x18" a.exr small.exr
refuse "scene" "other.exr: its scene (camera, background, objects or materials) is" a.exr other.exr
refuse "seed" "seed.exr: its seed is 5, a.exr's is 0" a.exr seed.exr
refuse "precision" "double.exr: its precision is double, a.exr's is float" a.exr double.exr
# every setting of the estimator is part of the identity, and the refusal names the one that differs
refuse "integrator" "path.exr: its integrator is path, a.exr's is nee" a.exr path.exr
refuse "max depth" "depth.exr: its max depth is 5, a.exr's is 16" a.exr depth.exr
refuse "missing" "cannot read missing.exr" a.exr missing.exr
refuse "not EXR" "text.exr: not an OpenEXR file" a.exr text.exr
# an output that is an input, or both outputs one file: a usage error, nothing read or written
cp a.exr a-kept.exr
refuse_usage() { # NAME LINE ARGS...
    local name=$1 want=$2
    shift 2
    check "$name" 2 "" "$snell" merge "$@"
    grep -qx -- "$want" err.txt && [ "$(wc -l < err.txt)" -eq 1 ] && pass || fail "$name: $(cat err.txt)"
    cmp -s a.exr a-kept.exr && pass || fail "$name: a.exr changed"
}
refuse_usage "--png an input" "snell merge: --png a.exr is the same file as the input a.exr: an output must not overwrite an input" \
    a.exr b.exr -o mm.exr --png a.exr
refuse_usage "-o an input" "snell merge: -o ./a.exr is the same file as the input a.exr: an output must not overwrite an input" \
    a.exr b.exr -o ./a.exr
refuse_usage "-o and --png one file" "snell merge: --png mm.exr is the same file as -o mm.exr: give each output its own path" \
    a.exr b.exr -o mm.exr --png mm.exr
refuse_usage "-o ''" "snell merge: -o: expected a path, got an empty string" a.exr b.exr -o ""
refuse_usage "-o m.png" "snell merge: -o m.png: -o writes an OpenEXR image (a PNG preview is --png); give it a .exr name" \
    a.exr b.exr -o m.png
[ ! -e mm.exr ] && [ ! -e m.png ] && pass || fail "a refused merge wrote: $(ls)"
check "--exposure without --png" 0 "warning: --exposure has no effect without --png" "$snell" merge a.exr b.exr -o mm.exr --exposure 1 -q
check "unwritable output" 1 "cannot write /nonexistent-dir/x.exr" "$snell" merge a.exr b.exr -o /nonexistent-dir/x.exr

# ---- the identity hashes the settings in effect, not the scene file's render block: a file saying
# seed 7 (and other spp) renders the image a --seed 7 override of the file saying 0 renders
sed 's/"render": {"spp": 256, "max_depth": 16, "seed": 0}/"render": {"spp": 3, "max_depth": 16, "seed": 7}/' "$scene" > seed7.json
cmp -s "$scene" seed7.json && fail "seed7.json is not another file"
r --spp 8 --seed 7 -o s7a.exr
"$snell" render seed7.json -q --width 24 --height 18 --spp 8 --sample-offset 8 -o s7b.exr
check "--seed 7 merges with a file saying seed 7" 0 "merged 2 images: 16 spp" "$snell" merge s7a.exr s7b.exr -o s7.exr
r --spp 16 --seed 7 -o s7whole.exr
within s7.exr s7whole.exr 1e-5
# an integrator asked for but without effect is not recorded as such: nee on a scene with no light
# to sample is path tracing, bit for bit, and merges with it
printf '%s' '{"camera": {"position": [0, 0, 4], "look_at": [0, 0, 0], "fov": 40}, "image": {"width": 8, "height": 6},
 "render": {"spp": 2}, "materials": {"m": {"type": "diffuse", "color": [0.5, 0.5, 0.5]}, "e": {"type": "emitter", "emission": [1, 1, 1]}},
 "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "m"},
             {"type": "plane", "point": [0, 3, 0], "normal": [0, -1, 0], "material": "e"}]}' > unlit.json
"$snell" render unlit.json -q --spp 4 --integrator nee -o u1.exr
"$snell" render unlit.json -q --spp 4 --sample-offset 4 --integrator path --no-specialize -o u2.exr
check "no-effect nee merges with path" 0 "merged 2 images" "$snell" merge u1.exr u2.exr -o u.exr
"$probe" u1.exr | grep -q " integrator=path max_depth=16$" && pass || fail "u1.exr's header: $("$probe" u1.exr)"
"$snell" render unlit.json -q --spp 4 --integrator path -o u3.exr
within u1.exr u3.exr 0

# ---- usage
check "merge --help" 0 "usage: snell merge" "$snell" merge --help
"$snell" --help | grep -q "merge A.exr B.exr" && pass || fail "snell --help does not list merge"
check "merge without -o" 2 "-o OUT.exr" "$snell" merge a.exr b.exr
check "merge without inputs" 2 "expected the images" "$snell" merge -o x.exr
check "merge bad option" 2 "unknown" "$snell" merge --bogus a.exr -o x.exr
"$snell" render --help | grep -q -- "--sample-offset K" && pass || fail "render --help lacks --sample-offset"
check "offset too large" 2 "would pass sample index 2^32 - 1" "$snell" render "$scene" -q --spp 8 --sample-offset 4294967290
check "offset not a number" 2 "sample-offset" "$snell" render "$scene" -q --spp 8 --sample-offset -1

finish
