#!/usr/bin/env bash
# test_adaptive.sh SNELL EXR_PROBE SCENES_DIR — issue 14's adaptive sampling from the command line:
# `snell render --adaptive` gives the image's mean spp as asked, per-pixel counts in the EXR's spp
# channel (uneven: more where the error is) and the header's spp the largest count; the image stays
# unbiased (its mean over seeds is the reference's); the bits (the
# image, its variance and the counts) are the same whatever the samples per launch and lanes; an
# adaptive render that ends at its uniform start is the uniform render; it lowers the true relMSE
# against a converged reference at equal spp on the glass sphere's caustic; with --target-error
# it stops at a round's end, deterministically; `snell merge` adds the counts of adaptive parts.
scenes=$(realpath "$3")
. "$(dirname "$0")/preamble.sh"
relmse() { metric "$1" "$2" relmse; }
size=(--width 48 --height 36)
s="$scenes/refraction.json"

# the same bits whatever the launches and lanes (rounds end at 24, 36 and 40 spp)
"$snell" render "$s" -q "${size[@]}" --adaptive --spp 40 -o a.exr || fail "adaptive render failed"
h=$(field a.exr hash)
for opts in "--samples-per-launch 1" "--samples-per-launch 7 --lanes 1" "--lanes 4" "--samples-per-launch 5 --lanes 8"; do
    # shellcheck disable=SC2086
    "$snell" render "$s" -q "${size[@]}" --adaptive --spp 40 $opts -o b.exr
    [ -n "$h" ] && [ "$(field b.exr hash)" = "$h" ] && pass || fail "adaptive bits differ with $opts: $("$probe" b.exr)"
done
# the counts: mean 40, uneven, at least the uniform start everywhere, the header's spp the largest
read -r mean lo hi <<< "$(field a.exr spp_mean) $(field a.exr spp_min) $(field a.exr spp_max)"
[ "$mean" = "40.000000" ] && pass || fail "mean spp $mean, want 40"
[ "${lo:-0}" -ge 16 ] && [ "${hi:-0}" -gt 80 ] && pass || fail "counts $lo..$hi: not adaptive"
[ "$(field a.exr spp)" = "$hi" ] && pass || fail "header spp $(field a.exr spp), largest count $hi"
"$snell" render "$s" "${size[@]}" --adaptive --spp 40 -o c.exr 2> err.txt
grep -q "rendered 40.0 spp a pixel on average (adaptive, at most $hi)" err.txt && pass || fail "summary: $(cat err.txt)"

# ending at the uniform start, it is the uniform render (the per-pixel kernel adds the same samples)
"$snell" render "$s" -q "${size[@]}" --adaptive --spp 12 -o u1.exr
"$snell" render "$s" -q "${size[@]}" --spp 12 -o u2.exr
d=$(metric u1.exr u2.exr max_abs)
[ "$(field u1.exr spp_max)" = 12 ] && [ "$(field u1.exr spp_min)" = 12 ] && awk -v d="${d:-1}" 'BEGIN { exit !(d == 0) }' &&
    [ "$(field u1.exr variance)" = "$(field u2.exr variance)" ] && pass ||
    fail "adaptive at 12 spp is not the uniform render: max_abs $d, $("$probe" u1.exr)"

# the point of it: lower true relMSE at equal spp where the noise is uneven (the glass sphere's
# caustic); the reference's own error is left out
"$snell" render "$s" -q "${size[@]}" --spp 8192 --seed 99 -o ref.exr
ref_rel=$(field ref.exr est_relmse)
"$snell" render "$s" -q "${size[@]}" --spp 96 --seed 5 -o uni.exr
"$snell" render "$s" -q "${size[@]}" --spp 96 --seed 5 --adaptive -o ada.exr
ru=$(relmse uni.exr ref.exr) ra=$(relmse ada.exr ref.exr)
gain=$(awk -v u="${ru:-0}" -v a="${ra:-1}" -v r="${ref_rel:-0}" 'BEGIN { printf "%.3f", (u - r) / (a - r) }')
echo "refraction 48x36, 96 spp: true relMSE uniform $ru, adaptive $ra (reference $ref_rel): gain $gain"
# (1.29 measured with cost-aware plans, which give up some of it for time: 1.12x at equal time
# on this scene at 320x240, docs/validation.md)
awk -v g="$gain" 'BEGIN { exit !(g >= 1.2) }' && pass || fail "adaptive gains only ${gain}x at equal spp"

# unbiased: each pixel's count is planned from its neighbours' samples, not its own, so the image's
# mean over seeds is the reference's (a plan that looked at the pixel itself fell 1.6% short here,
# 24 standard errors, on the caustic's fireflies)
for seed in $(seq 1 16); do
    "$snell" render "$s" -q "${size[@]}" --spp 64 --seed "$seed" --adaptive -o s.exr
    field s.exr mean
done > means.txt
read -r bias se <<< "$(awk -v r="$(field ref.exr mean)" '{ s += $1; ss += $1 * $1; n++ }
    END { m = s / n; printf "%.6g %.6g", m / r - 1, sqrt((ss / n - m * m) / (n - 1)) / r }' means.txt)"
echo "refraction 48x36, 64 spp, 16 seeds: the image's mean against the reference's ${bias} (standard error ${se})"
awk -v b="$bias" -v e="$se" 'BEGIN { exit !(b * b <= 9 * e * e) }' && pass || fail "adaptive is biased: ${bias} (se ${se})"

# --target-error: checked at each round's end, the same stop whatever the launches
"$snell" render "$s" -q "${size[@]}" --adaptive --target-error 0.05 -o t1.exr
"$snell" render "$s" "${size[@]}" --adaptive --target-error 0.05 --samples-per-launch 3 -o t2.exr 2> err.txt
grep -q "stopped by target error" err.txt && pass || fail "target: $(cat err.txt)"
[ "$(field t1.exr hash)" = "$(field t2.exr hash)" ] && pass || fail "the target's stop depends on the launches"
awk -v x="$(field t1.exr est_relmse)" 'BEGIN { exit !(x <= 0.05) }' && pass || fail "stopped above the target: $("$probe" t1.exr)"

# merge: adaptive parts of disjoint samples add their counts; merging one part alone keeps it
"$snell" render "$s" -q "${size[@]}" --adaptive --spp 24 --sample-offset 1000 -o p2.exr
"$snell" merge a.exr p2.exr -o m.exr 2> err.txt || fail "merge failed: $(cat err.txt)"
[ "$(field m.exr spp_mean)" = "64.000000" ] && [ "$(field m.exr spp_min)" -ge 32 ] && pass ||
    fail "merged counts: $("$probe" m.exr)"
grep -q "64.0 spp a pixel on average (adaptive)" err.txt && pass || fail "merge summary: $(cat err.txt)"
"$snell" merge a.exr -o m1.exr 2> /dev/null
if [ "${SN_TEST_SAMPLER:-}" = sobol ]; then # the variance is rebuilt from the replicates' float means (issue 27)
    d=$(metric m1.exr a.exr max_abs) # compare --json prints 0.0
    awk -v d="${d:-1}" 'BEGIN { exit !(d == 0) }' && pass || fail "one adaptive sobol part merged alone changed: max_abs $d"
    awk -v a="$(field a.exr est_rmse)" -v b="$(field m1.exr est_rmse)" 'BEGIN { exit !(a > 0 && b > 0.999 * a && b < 1.001 * a) }' &&
        pass || fail "one adaptive sobol part merged alone: its estimate $(field m1.exr est_rmse), the part's $(field a.exr est_rmse)"
else
    [ "$(field m1.exr hash)" = "$h" ] && pass || fail "one adaptive part merged alone changed: $("$probe" m1.exr)"
fi
"$snell" merge a.exr u2.exr -o m2.exr 2> /dev/null # adaptive + uniform (samples 0..11 overlap 0..39)
[ $? -eq 1 ] && pass || fail "overlapping adaptive and uniform parts merged"
"$snell" render "$s" -q "${size[@]}" --spp 10 --sample-offset 5000 -o u3.exr
"$snell" merge a.exr u3.exr -o m3.exr 2> /dev/null && [ "$(field m3.exr spp_mean)" = "50.000000" ] &&
    [ "$(field m3.exr spp_min)" -ge 26 ] && [ -n "$(field m3.exr est_rmse)" ] && pass || fail "adaptive + uniform: $("$probe" m3.exr)"

# a reference is uniform: it does not resume an adaptive render (under sobol the sampler, which a
# reference's independent samples do not share, is the first difference it names)
cp a.exr r.exr
"$snell" reference "$s" -q "${size[@]}" --precision float --spp 80 -o r.exr 2> err.txt
rc=$? why="it is an adaptive render"
[ "${SN_TEST_SAMPLER:-}" = sobol ] && why="its sampler is sobol"
[ $rc -eq 1 ] && grep -q "cannot resume r.exr: $why" err.txt && pass || fail "reference resumed an adaptive render: $(cat err.txt)"

finish
