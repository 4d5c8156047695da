#!/usr/bin/env bash
# test_target.sh SNELL EXR_PROBE SCENES_DIR — issue 14's render to a target error: `snell render
# --target-error E` stops when the estimated relMSE is <= E, and then the true relMSE (against a
# converged reference, less the reference's own estimated relMSE) is within 1.3x of E on an evenly
# lit box, the glass sphere's caustic, showcase (dark pixels beside glass: 1.40x E at 0.01 when
# the estimate trusted means of relative error up to 1/4) and SmallptGPU's glass-sphere box; the
# stop is deterministic (the checks fall at fixed spp, whatever the launches); with --spp or
# --seconds, whichever first, and the summary names the limit that stopped it.
scenes=$(realpath "$3")
. "$(dirname "$0")/preamble.sh"
size=(--width 48 --height 36)

echo "| scene | E | spp at the stop | est. relMSE | true relMSE | true / E |"
echo "|---|---|---|---|---|---|"
for sc in cornell.json refraction.json showcase.json bench/smallptgpu-cornell.json; do
    name=$(basename "$sc" .json)
    "$snell" render "$scenes/$sc" -q "${size[@]}" --spp 4096 --seed 99 -o "ref-$name.exr"
    ref_rel=$(field "ref-$name.exr" est_relmse)
    for e in 0.05 0.01; do
        "$snell" render "$scenes/$sc" "${size[@]}" --target-error "$e" -o "t-$name-$e.exr" 2> err.txt
        grep -q "stopped by target error" err.txt || fail "$name E=$e: $(cat err.txt)"
        spp=$(field "t-$name-$e.exr" spp) est=$(field "t-$name-$e.exr" est_relmse)
        t=$(metric "t-$name-$e.exr" "ref-$name.exr" relmse)
        read -r truth ratio <<< "$(awk -v t="${t:-0}" -v r="${ref_rel:-0}" -v e="$e" 'BEGIN { printf "%.4g %.3f", t - r, (t - r) / e }')"
        echo "| $name | $e | $spp | $est | $truth | $ratio |"
        awk -v q="$ratio" 'BEGIN { exit !(q >= 1 / 1.3 && q <= 1.3) }' && pass ||
            fail "$name E=$e: true relMSE $truth at the stop ($spp spp) is not within 1.3x of E"
        awk -v x="${est:-1}" -v e="$e" 'BEGIN { exit !(x <= e) }' && pass || fail "$name E=$e: the file's estimate $est > E"
    done
done

# deterministic: other launches, the same stop and the same bits
s="$scenes/cornell.json"
"$snell" render "$s" -q "${size[@]}" --target-error 0.02 -o d1.exr
"$snell" render "$s" -q "${size[@]}" --target-error 0.02 --samples-per-launch 3 -o d2.exr
d=$(metric d1.exr d2.exr max_abs)
[ "$(field d1.exr spp)" = "$(field d2.exr spp)" ] && awk -v d="${d:-1}" 'BEGIN { exit !(d == 0) }' && pass ||
    fail "the stop depends on the launches: $(field d1.exr spp) vs $(field d2.exr spp) spp, max_abs $d"
# whichever first, and the summary says which
"$snell" render "$s" "${size[@]}" --target-error 0.001 --spp 40 -o w1.exr 2> err.txt
grep -q "rendered 40 spp.*stopped by spp" err.txt && pass || fail "--spp first: $(cat err.txt)"
"$snell" render "$s" "${size[@]}" --target-error 1e-9 --seconds 0.3 -o w2.exr 2> err.txt
grep -q "stopped by time" err.txt && pass || fail "--seconds first: $(cat err.txt)"
"$snell" render "$s" "${size[@]}" --target-error 0.5 --spp 100000 -o w3.exr 2> err.txt
grep -q "rendered 16 spp.*stopped by target error" err.txt && pass ||
    fail "the target first (met at once: stopped at the minimum, 16 spp): $(cat err.txt)"
"$snell" render "$s" "${size[@]}" --target-error 0 -o w4.exr 2> err.txt
[ $? -eq 2 ] && pass || fail "--target-error 0 accepted: $(cat err.txt)"

finish
