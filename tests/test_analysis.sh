#!/usr/bin/env bash
# test_analysis.sh SNELL EXR_PROBE — `snell reference`, `snell compare` and `snell converge` as a
# user meets them: resumable references (a resumed reference equals a one-shot one), refusals with
# one-line messages, and converge on a tiny scene with a fixed seed: its CSV's error falls, the
# log-log slope of RMSE against spp lies in [-0.65, -0.35], and a rerun gives the same numbers.
. "$(dirname "$0")/preamble.sh"

# Lit mostly by the sky (the background) and a dim emitter: light-tailed sample values, so RMSE
# falls smoothly and the slope at 256 spp is close to -1/2 (measured -0.499, r^2 0.999).
cat > tiny.json << 'JSON'
{"camera": {"position": [0, 1, 4], "look_at": [0, 0.6, 0], "fov": 45},
 "image": {"width": 32, "height": 24}, "render": {"spp": 4, "max_depth": 4, "seed": 7},
 "background": [0.8, 0.85, 1.0],
 "materials": {"w": {"type": "diffuse", "color": [0.7, 0.7, 0.7]}, "r": {"type": "diffuse", "color": [0.7, 0.2, 0.2]},
               "e": {"type": "emitter", "emission": [2, 2, 2]}},
 "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "w"},
             {"type": "plane", "point": [0, 0, -2], "normal": [0, 0, 1], "material": "w"},
             {"type": "sphere", "center": [0, 0.5, 0], "radius": 0.5, "material": "r"},
             {"type": "sphere", "center": [1.2, 1.6, 0.2], "radius": 0.4, "material": "e"}]}
JSON
sed 's/"background": \[0.8, 0.85, 1.0\]/"background": [0.7, 0.85, 1.0]/' tiny.json > other.json
cmp -s tiny.json other.json && echo "FAIL: other.json is not another scene" && exit 1

# ---- help and usage
for c in reference compare converge; do
    check "$c --help" 0 "usage: snell $c" "$snell" $c --help
done
"$snell" --help | grep -q "converge SCENE.json" && pass || fail "snell --help does not list converge"
check "reference without spp" 2 "--spp" "$snell" reference tiny.json -q
check "reference bad precision" 2 "precision" "$snell" reference tiny.json --spp 4 --precision half
# issue 27: sobol is the default sampler of a render, not of a reference, which renders independent
# samples whatever the scene says and refuses to be asked for sobol
"$snell" render tiny.json -q -o def.exr && "$snell" render tiny.json -q --sampler sobol -o sob.exr &&
    "$snell" render tiny.json -q --sampler independent -o ind.exr || fail "sampler renders"
d=$(metric def.exr sob.exr max_abs) i=$(metric def.exr ind.exr max_abs)
awk -v d="${d:-1}" -v i="${i:-0}" 'BEGIN { exit !(d == 0 && i > 0) }' && pass ||
    fail "the default sampler is not sobol: max_abs $d against sobol, $i against independent"
check "reference --sampler sobol" 2 "a reference renders independent samples" "$snell" reference tiny.json --spp 4 --sampler sobol -o r.exr
sed 's/"seed": 7}/"seed": 7, "sampler": "sobol"}/' tiny.json > tiny-sobol.json
cmp -s tiny.json tiny-sobol.json && fail "tiny-sobol.json is not another file"
"$snell" reference tiny.json -q --spp 4 -o r1.exr && "$snell" reference tiny-sobol.json -q --spp 4 -o r2.exr &&
    [ "$(field r1.exr hash)" = "$(field r2.exr hash)" ] && pass || fail "a reference of a sobol scene is not independent"
# issue 14: without a reference the curve is the estimated error (its CSV's rmse, relmse empty)
check "converge without reference" 0 "fit (float): log10 est.rmse" "$snell" converge tiny.json --spp 64 --csv noref.csv
[ "$(head -1 noref.csv)" = "seconds,spp,rmse,relmse,samples_per_s,est_rmse,est_relmse" ] && pass || fail "no-reference CSV: $(head -2 noref.csv)"
awk -F, 'NR == 3 { f = $6 } NR > 1 && ($3 != "" || $4 != "") { bad = 1 } END { exit bad || !($6 > 0 && $6 < f / 3) }' noref.csv \
    && pass || fail "no-reference CSV: the estimate does not fall, or rmse is filled: $(tail -2 noref.csv)"
check "converge without mode" 2 "--seconds" "$snell" converge tiny.json --reference x.exr
check "converge both modes" 2 "--seconds" "$snell" converge tiny.json --reference x.exr --spp 8 --seconds 1
check "converge missing reference" 1 "x.exr" "$snell" converge tiny.json --reference x.exr --spp 8

# ---- outputs never overwrite inputs; empty paths and misnamed formats are usage errors
echo "not an image" > scratch.exr
cp tiny.json tiny-kept.json
usage_line() { # NAME LINE COMMAND...: exit 2 with exactly that one line, the inputs unchanged
    local name=$1 want=$2
    shift 2
    check "$name" 2 "" "$@"
    grep -qx -- "$want" err.txt && [ "$(wc -l < err.txt)" -eq 1 ] && cmp -s tiny.json tiny-kept.json && pass ||
        fail "$name: $(cat err.txt)"
}
usage_line "reference -o the scene" "snell reference: -o tiny.json is the same file as the scene tiny.json: an output must not overwrite an input" \
    "$snell" reference tiny.json --spp 4 -o tiny.json
usage_line "reference --png its -o" "snell reference: --png r0.exr is the same file as -o r0.exr: give each output its own path" \
    "$snell" reference tiny.json --spp 4 -o r0.exr --png r0.exr
usage_line "compare --diff A" "snell compare: --diff ./scratch.exr is the same file as image A scratch.exr: an output must not overwrite an input" \
    "$snell" compare scratch.exr tiny.json --diff ./scratch.exr
usage_line "compare --diff .exr" "snell compare: --diff d.exr: --diff writes a PNG image; give it a .png name" \
    "$snell" compare scratch.exr scratch.exr --diff d.exr
usage_line "compare --diff ''" "snell compare: --diff: expected a path, got an empty string" \
    "$snell" compare scratch.exr scratch.exr --diff ""
usage_line "converge --csv ''" "snell converge: --csv: expected a path, got an empty string" \
    "$snell" converge tiny.json --reference scratch.exr --spp 8 --csv ""
usage_line "converge --plot ''" "snell converge: --plot: expected a path, got an empty string" \
    "$snell" converge tiny.json --reference scratch.exr --spp 8 --plot ""
usage_line "converge --csv the reference" "snell converge: --csv scratch.exr is the same file as --reference scratch.exr: an output must not overwrite an input" \
    "$snell" converge tiny.json --reference scratch.exr --spp 8 --csv scratch.exr
usage_line "converge --plot the scene's" "snell converge: --plot tiny.json is the same file as the scene tiny.json: an output must not overwrite an input" \
    "$snell" converge tiny.json --reference scratch.exr --spp 8 --plot tiny.json
usage_line "converge --plot a --csv" "snell converge: --plot c-float.csv is the same file as --csv c-float.csv: give each output its own path" \
    "$snell" converge tiny.json --reference scratch.exr --spp 8 --compare-precision --csv c.csv --plot c-float.csv
ls r0.exr* d.exr c-float.csv > /dev/null 2>&1 && fail "refused commands wrote: $(ls)" || pass

# ---- reference: fresh, resumed, refused
check "reference 8" 0 "reference 8 spp" "$snell" reference tiny.json --spp 8 -o r.exr
"$probe" r.exr | grep -q "width=32 height=24 spp=8 seed=7 .*precision=double" && pass || fail "r.exr header: $("$probe" r.exr)"
check "reference resume" 0 "added 16 to 8" "$snell" reference tiny.json --spp 24 -o r.exr
[ "$(field r.exr spp)" = 24 ] && pass || fail "resumed spp: $(field r.exr spp)"
check "reference one-shot" 0 "" "$snell" reference tiny.json --spp 24 -o once.exr -q
# the same samples either way: equal up to float rounding of the stored means
check "resumed equals one-shot" 0 "" "$snell" compare r.exr once.exr --threshold 1e-6
check "reference already done" 0 "already has 24 spp" "$snell" reference tiny.json --spp 24 -o r.exr
check "resume other seed" 1 "seed is 7, this render's is 3" "$snell" reference tiny.json --spp 32 --seed 3 -o r.exr
check "resume other precision" 1 "precision is double" "$snell" reference tiny.json --spp 32 --precision float -o r.exr
check "resume other size" 1 "size is 32x24" "$snell" reference tiny.json --spp 32 --width 16 -o r.exr
check "resume other scene" 1 "cannot resume r.exr: its scene" "$snell" reference other.json --spp 32 -o r.exr
check "resume other integrator" 1 "cannot resume r.exr: its integrator is nee, this render's is path" \
    "$snell" reference tiny.json --spp 32 --integrator path -o r.exr
check "resume other depth" 1 "cannot resume r.exr: its max depth is 4, this render's is 9" \
    "$snell" reference tiny.json --spp 32 --max-depth 9 -o r.exr
# the scene file's render block is not the identity: a copy saying seed 7 and other spp resumes it
sed 's/"render": {"spp": 4, "max_depth": 4, "seed": 7}/"render": {"spp": 99, "max_depth": 4, "seed": 7}/' tiny.json > tiny99.json
cp r.exr r-copy.exr
check "resume from a file with another spp" 0 "added 8 to 24" "$snell" reference tiny99.json --spp 32 -o r-copy.exr
echo "not an image" > text.exr
check "resume non-EXR" 1 "not an OpenEXR file" "$snell" reference tiny.json --spp 8 -o text.exr
[ "$(field r.exr spp)" = 24 ] && pass || fail "a refusal changed r.exr: spp $(field r.exr spp)"
wc -l < err.txt | grep -qx 1 && pass || fail "refusal is not one line: $(cat err.txt)"
check "reference unwritable" 1 "cannot write /nonexistent-dir/r.exr" "$snell" reference tiny.json --spp 8 -o /nonexistent-dir/r.exr

# Ctrl-C saves a reference that resumes
# (spawn: default dispositions; the signal waits for the stage "render", see test_cli.sh)
rm -f ready
SNELL_READY_FILE=ready spawn "$snell" reference tiny.json --spp 100000000 --width 64 --height 48 -o int.exr -q 2> err.txt
wait_stage ready render $pid
kill -INT $pid
reap_one $pid
got=$(field int.exr spp)
if [ $rc -eq 130 ] && [ "${got:-0}" -gt 0 ] && [ "${got:-0}" -lt 100000000 ]; then pass; else fail "SIGINT: exit $rc, spp ${got:-none}"; fi
check "resume after SIGINT" 0 "" "$snell" reference tiny.json --spp $((${got:-0} + 5)) --width 64 --height 48 -o int.exr -q
[ "$(field int.exr spp)" = $((${got:-0} + 5)) ] && pass || fail "resumed after SIGINT: spp $(field int.exr spp)"
# SIGTERM (a batch scheduler's stop) saves it the same way: exit 143, and it resumes
before=$(field int.exr spp)
rm -f ready
SNELL_READY_FILE=ready spawn "$snell" reference tiny.json --spp 100000000 --width 64 --height 48 -o int.exr -q 2> err.txt
wait_stage ready render $pid
kill -TERM $pid
reap_one $pid
got=$(field int.exr spp)
if [ $rc -eq 143 ] && [ "${got:-0}" -gt "${before:-0}" ] && grep -q "^snell: interrupted (SIGTERM): finishing the pass in flight, then writing int.exr, still resumable" err.txt; then
    pass
else
    fail "SIGTERM: exit $rc, spp ${before:-none} -> ${got:-none}: $(cat err.txt)"
fi
ls ./*.tmp.* > /dev/null 2>&1 && fail "temporary files left behind: $(ls)" || pass

# ---- converge
check "reference 4096" 0 "" "$snell" reference tiny.json --spp 4096 -o ref.exr -q
check "converge other size" 1 "ref.exr is 32x24 but the render is 16x24" "$snell" converge tiny.json --reference ref.exr --spp 8 --width 16
check "converge other scene" 1 "ref.exr shows another image: its scene (camera, background, objects or materials) is" \
    "$snell" converge other.json --reference ref.exr --spp 8
check "converge other depth" 1 "ref.exr shows another image: its max depth is 4, this render's is 3" \
    "$snell" converge tiny.json --reference ref.exr --spp 8 --max-depth 3
# a reference of another integrator shows the same image: accepted (path against a NEE reference)
check "converge --integrator path against a nee reference" 0 "integrator path" \
    "$snell" converge tiny.json --reference ref.exr --spp 8 --integrator path
check "converge plot without gnuplot" 3 "gnuplot-nox" env PATH=/nonexistent "$snell" converge tiny.json --reference ref.exr --spp 8 --plot p.png

check "converge --spp" 0 "fit (float)" "$snell" converge tiny.json --reference ref.exr --spp 256 --csv c.csv --plot c.png
cp out.txt converge.txt
grep -q "samples from 4096 on" converge.txt && pass || fail "same seed as the reference: samples should start after its 4096"
[ "$(head -1 c.csv)" = "seconds,spp,rmse,relmse,samples_per_s,est_rmse,est_relmse" ] && pass || fail "CSV header: $(head -1 c.csv)"
# with a reference both curves: the estimate beside the true error, within 1.5x of it at the end (a
# tiny image, one seed)
awk -F, 'END { r = $6 / $3; exit !(r > 1 / 1.5 && r < 1.5) }' c.csv && pass || fail "estimated vs true RMSE at the end: $(tail -1 c.csv)"
rows=$(($(wc -l < c.csv) - 1))
[ "$rows" -ge 12 ] && pass || fail "CSV has $rows checkpoints"
# spp increasing, ending at 256; the error falls: last below first / 8 (ideal: / 16)
awk -F, 'NR > 2 && $2 <= p { bad = 1 } NR > 1 { p = $2 } END { exit bad || p != 256 }' c.csv && pass || fail "spp column: $(cut -d, -f2 c.csv | tr '\n' ' ')"
awk -F, 'NR == 2 { f = $3 } END { exit !($3 < f / 8) }' c.csv && pass || fail "error does not fall: $(cut -d, -f3 c.csv | tr '\n' ' ')"
# least-squares slope of log rmse against log spp, computed here independently of snell
slope=$(awk -F, 'NR > 1 { x = log($2); y = log($3); n++; sx += x; sy += y; sxx += x * x; sxy += x * y }
    END { printf "%.4f", (n * sxy - sx * sy) / (n * sxx - sx * sx) }' c.csv)
awk -v s="$slope" 'BEGIN { exit !(s >= -0.65 && s <= -0.35) }' && pass || fail "fitted slope $slope outside [-0.65, -0.35]"
printed=$(sed -n 's/^fit (float): .* \([-+][0-9.]*\) log10 spp.*/\1/p' converge.txt)
awk -v a="$slope" -v b="$printed" 'BEGIN { d = a - b; exit !(d < 0.001 && d > -0.001) }' && pass || fail "printed slope '$printed' vs $slope"
echo "converge --spp 256 on the tiny scene: slope $slope ($(grep '^fit' converge.txt))"
head -c 8 c.png | od -An -c | grep -q "P   N   G" && pass || fail "c.png is not a PNG"
grep -q "read-back and metrics took" converge.txt && pass || fail "no overhead line"
# deterministic with the seed: a rerun gives the same spp, rmse and relmse
check "converge rerun" 0 "" "$snell" converge tiny.json --reference ref.exr --spp 256 --csv c2.csv -q
if diff <(cut -d, -f2-4 c.csv) <(cut -d, -f2-4 c2.csv) > /dev/null; then pass; else fail "rerun differs"; fi

# time checkpoints: increasing seconds, ending at the limit (rendering time only)
check "converge --seconds" 0 "fit (float)" "$snell" converge tiny.json --reference ref.exr --seconds 1 --csv t.csv
rows=$(($(wc -l < t.csv) - 1))
[ "$rows" -ge 8 ] && pass || fail "time CSV has $rows checkpoints"
awk -F, 'NR > 2 && ($1 <= t || $2 < s) { bad = 1 } NR > 1 { t = $1; s = $2 } END { exit bad || t < 0.99 || t > 1.3 }' t.csv \
    && pass || fail "time CSV: $(cut -d, -f1,2 t.csv | tr '\n' ' ')"

# both precisions: two CSVs, one plot
check "converge --compare-precision" 0 "fit (double)" "$snell" converge tiny.json --reference ref.exr --spp 32 --compare-precision --csv p.csv --plot p.png
[ -s p-float.csv ] && [ -s p-double.csv ] && [ -s p.png ] && pass || fail "compare-precision outputs: $(ls)"
# uniform against adaptive sampling: two CSVs (the adaptive one's spp its mean), one plot; not with
# --compare-precision too
check "converge --compare-adaptive" 0 "fit (adaptive)" "$snell" converge tiny.json --reference ref.exr --spp 64 --compare-adaptive --csv a.csv --plot a.png
[ -s a-uniform.csv ] && [ -s a-adaptive.csv ] && [ -s a.png ] && grep -q "^adaptive sampling:" out.txt && pass ||
    fail "compare-adaptive outputs: $(ls)"
[ "$(tail -1 a-adaptive.csv | cut -d, -f2)" = 64 ] && pass || fail "adaptive CSV's last spp: $(tail -1 a-adaptive.csv)"
# independent against sobol samples (issue 27): two CSVs, one plot; the reference (independent)
# shows the same image whatever the sampler
check "converge --compare-sampler" 0 "fit (sobol)" "$snell" converge tiny.json --reference ref.exr --spp 32 --compare-sampler --csv s.csv --plot s.png
[ -s s-independent.csv ] && [ -s s-sobol.csv ] && [ -s s.png ] && grep -q "^sobol sampler:" out.txt && pass ||
    fail "compare-sampler outputs: $(ls)"
check "converge --sampler sobol against an independent reference" 0 "fit (float)" "$snell" converge tiny.json --reference ref.exr --spp 16 --sampler sobol
check "converge: one comparison at a time" 2 "one of --compare-precision, --compare-adaptive and --compare-sampler" "$snell" converge tiny.json --spp 8 --compare-adaptive --compare-precision
check "converge: one comparison at a time (sampler)" 2 "one of --compare-precision" "$snell" converge tiny.json --spp 8 --compare-sampler --compare-precision
ls ./*.tmp.* > /dev/null 2>&1 && fail "temporary files left behind: $(ls)" || pass

finish
