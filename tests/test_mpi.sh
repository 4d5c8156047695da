#!/usr/bin/env bash
# test_mpi.sh SNELL EXR_PROBE SCENES_DIR MPIEXEC [quick] — `mpirun -np N snell render` as a cluster user
# meets it: N ranks give the image one process gives with the same seed and total spp (up to the
# order of float additions), whatever N and however the spp splits; --seconds renders on every
# rank and records the disjoint ranges; a rank without a device, or a killed rank, fails the job
# with a message from rank 0 and no image; Ctrl-C saves the image so far. Runs as root in CI, so
# Open MPI is told that is intended; --oversubscribe lets 3 ranks share 2 cores. "quick" (the
# ASan build, several times slower) keeps the equality, merge and no-device checks only. Adaptive
# sampling: N ranks give one process's image bit for bit.
scenes=$(realpath "$3") mpiexec=$4 quick=${5:-}
. "$(dirname "$0")/preamble.sh"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
# One machine: no ssh needed to start ranks (CI images may have none), no InfiniBand/network
# probing, shared memory between the ranks (without CMA, which containers often forbid).
export OMPI_MCA_plm=isolated OMPI_MCA_btl=self,vader OMPI_MCA_btl_vader_single_copy_mechanism=none
# In the ASan build: Open MPI dlcloses its components at MPI_Finalize, so LeakSanitizer can
# neither name nor suppress what they keep (frames in "<unknown module>"); leak checking is off
# for the ranks, every other ASan/UBSan check stays on. No effect on an uninstrumented build.
export ASAN_OPTIONS="${ASAN_OPTIONS:+$ASAN_OPTIONS:}detect_leaks=0"
mpi() { local np=$1; shift; timeout 60 "$mpiexec" --oversubscribe -np "$np" "$@"; }

scene="$scenes/cornell.json"
opts=(-q --width 24 --height 18)

# ---- N ranks equal one process
"$snell" render "$scene" "${opts[@]}" --spp 16 -o one16.exr
mpi 2 "$snell" render "$scene" "${opts[@]}" --spp 16 -o two16.exr; rc=$?
[ $rc -eq 0 ] && [ "$(field two16.exr spp)" = 16 ] && pass || fail "np 2: exit $rc, $("$probe" two16.exr 2>&1)"
within two16.exr one16.exr 1e-5
# issue 14: the ranks reduce their sums of squares too: the job's estimate is one process's
e1=$(field one16.exr est_relmse) e2=$(field two16.exr est_relmse)
echo "est. relMSE: one process $e1, 2 ranks $e2"
awk -v a="${e1:-0}" -v b="${e2:-1}" 'BEGIN { exit !(a > 0 && (a - b) / a < 1e-5 && (b - a) / a < 1e-5) }' && pass ||
    fail "2 ranks' estimate ${e2:-none} is not one process's ${e1:-none}"
if [ -z "$quick" ]; then
# an uneven split (7 = 3 + 2 + 2) on 3 ranks
"$snell" render "$scene" "${opts[@]}" --spp 7 -o one7.exr
mpi 3 "$snell" render "$scene" "${opts[@]}" --spp 7 -o three7.exr; rc=$?
[ $rc -eq 0 ] && [ "$(field three7.exr spp)" = 7 ] && pass || fail "np 3: exit $rc, $("$probe" three7.exr 2>&1)"
within three7.exr one7.exr 1e-5
# more ranks than samples: the idle rank renders nothing and the image is still whole
mpi 3 "$snell" render "$scene" "${opts[@]}" --spp 2 -o three2.exr && pass || fail "np 3 --spp 2: exit $?"
"$snell" render "$scene" "${opts[@]}" --spp 2 -o one2.exr
within three2.exr one2.exr 1e-5
fi
# an MPI job for a piece (--sample-offset) merges with a one-process piece into the whole
mpi 2 "$snell" render "$scene" "${opts[@]}" --spp 8 --sample-offset 8 -o upper.exr
"$snell" render "$scene" "${opts[@]}" --spp 8 -o lower.exr
"$snell" merge lower.exr upper.exr -o merged16.exr -q && pass || fail "merge of an MPI piece: exit $?"
within merged16.exr one16.exr 1e-5

# issue 27: sobol on N ranks: each rank's second sums (its odd samples' sums) add up like the sums,
# so the image and its estimate are one process's, on an even split (8 + 8) and an uneven one
# (3 + 2 + 2: ranks start at odd sample indices), and adaptive sampling's bits are one process's
"$snell" render "$scene" "${opts[@]}" --spp 16 --sampler sobol -o sob1.exr
mpi 2 "$snell" render "$scene" "${opts[@]}" --spp 16 --sampler sobol -o sob2.exr; rc=$?
[ $rc -eq 0 ] && [ "$(field sob2.exr spp)" = 16 ] && pass || fail "sobol, np 2: exit $rc, $("$probe" sob2.exr 2>&1)"
within sob2.exr sob1.exr 1e-5
e1=$(field sob1.exr est_relmse) e2=$(field sob2.exr est_relmse)
awk -v a="${e1:-0}" -v b="${e2:-1}" 'BEGIN { exit !(a > 0 && (a - b) / a < 1e-5 && (b - a) / a < 1e-5) }' && pass ||
    fail "sobol: 2 ranks' estimate ${e2:-none} is not one process's ${e1:-none}"
if [ -z "$quick" ]; then
"$snell" render "$scene" "${opts[@]}" --spp 7 --sampler sobol -o sob7.exr
mpi 3 "$snell" render "$scene" "${opts[@]}" --spp 7 --sampler sobol -o sob7x3.exr; rc=$?
[ $rc -eq 0 ] && pass || fail "sobol, np 3 --spp 7: exit $rc"
within sob7x3.exr sob7.exr 1e-5
e1=$(field sob7.exr est_relmse) e2=$(field sob7x3.exr est_relmse)
awk -v a="${e1:-0}" -v b="${e2:-1}" 'BEGIN { exit !(a > 0 && (a - b) / a < 1e-5 && (b - a) / a < 1e-5) }' && pass ||
    fail "sobol: 3 ranks' estimate ${e2:-none} is not one process's ${e1:-none}"
"$snell" render "$scenes/refraction.json" -q --width 48 --height 36 --spp 40 --adaptive --sampler sobol -o sad1.exr
mpi 2 "$snell" render "$scenes/refraction.json" -q --width 48 --height 36 --spp 40 --adaptive --sampler sobol \
    -o sad2.exr; rc=$?
[ $rc -eq 0 ] && [ -n "$(field sad1.exr hash)" ] && [ "$(field sad2.exr hash)" = "$(field sad1.exr hash)" ] && pass ||
    fail "sobol adaptive on 2 ranks (exit $rc): $("$probe" sad2.exr 2>&1 | sed -n 3p) against $("$probe" sad1.exr | sed -n 3p)"
fi

# issue 14: adaptive sampling under mpirun: each rank renders every sample of its own rows and
# rank 0 plans each round from the job's sums, which are one process's: the image, its variance
# and its per-pixel counts are one process's bit for bit (hash), on 2 ranks and on 3 (rows split
# unevenly; a scene whose first plan is flat, which stays uniform, too)
ra="$scenes/refraction.json"
"$snell" render "$ra" -q --width 48 --height 36 --spp 40 --adaptive -o ad1.exr
mpi 2 "$snell" render "$ra" -q --width 48 --height 36 --spp 40 --adaptive -o ad2.exr; rc=$?
[ $rc -eq 0 ] && [ -n "$(field ad1.exr hash)" ] && [ "$(field ad2.exr hash)" = "$(field ad1.exr hash)" ] &&
    [ "$(field ad2.exr spp_max)" = "$(field ad1.exr spp_max)" ] && [ "$(field ad2.exr spp_mean)" = 40.000000 ] && pass ||
    fail "adaptive on 2 ranks (exit $rc) is not one process's: $("$probe" ad2.exr 2>&1 | sed -n 3p) against $("$probe" ad1.exr | sed -n 3p)"
if [ -z "$quick" ]; then
for sc in refraction cornell; do
    "$snell" render "$scenes/$sc.json" -q --width 50 --height 37 --spp 50 --adaptive -o ad1.exr
    mpi 3 "$snell" render "$scenes/$sc.json" -q --width 50 --height 37 --spp 50 --adaptive -o ad3.exr; rc=$?
    [ $rc -eq 0 ] && [ "$(field ad3.exr hash)" = "$(field ad1.exr hash)" ] && pass ||
        fail "adaptive $sc on 3 ranks (exit $rc): $("$probe" ad3.exr 2>&1 | sed -n 3p) against $("$probe" ad1.exr | sed -n 3p)"
done
fi

# --target-error under mpirun: rank 0 estimates the job's image (at the first pass past each check,
# or with --adaptive at each round's end, as one process does: the same image bit for bit) and
# every rank stops; the estimate at the stop is at the target
mpi 2 "$snell" render "$scene" --width 24 --height 18 --target-error 0.02 -o t.exr 2> err.txt; rc=$?
rel=$(field t.exr est_relmse)
[ $rc -eq 0 ] && grep -q "stopped by target error" err.txt && awk -v r="${rel:-1}" 'BEGIN { exit !(r <= 0.02) }' && pass ||
    fail "--target-error under mpirun: exit $rc, est. relMSE ${rel:-none}: $(cat err.txt)"
"$snell" render "$ra" -q --width 48 --height 36 --target-error 0.05 --adaptive -o ta1.exr
mpi 2 "$snell" render "$ra" -q --width 48 --height 36 --target-error 0.05 --adaptive -o ta2.exr; rc=$?
[ $rc -eq 0 ] && [ -n "$(field ta1.exr hash)" ] && [ "$(field ta2.exr hash)" = "$(field ta1.exr hash)" ] && pass ||
    fail "adaptive --target-error on 2 ranks (exit $rc): $("$probe" ta2.exr 2>&1 | sed -n 3p) against $("$probe" ta1.exr | sed -n 3p)"

# progress and the summary on rank 0 only; PoCL threads per rank: the node's cores shared
# between its ranks
cores=$(nproc); want=$((cores / 2)); [ $want -ge 1 ] || want=1
mpi 2 "$snell" render "$scene" --width 24 --height 18 --spp 4 -o p.exr --stats 2> err.txt
[ "$(grep -c '^rendered 4 spp at 24x18 on 2 ranks' err.txt)" = 1 ] && pass || fail "summary lines: $(cat err.txt)"
[ "$(grep -c '^progress: 100%' err.txt)" = 1 ] && pass || fail "progress not from rank 0 alone: $(cat err.txt)"
grep -q "$want OpenCL threads per rank" err.txt && pass || fail "threads per rank (want $want): $(cat err.txt)"

if [ -z "$quick" ]; then
# ---- --seconds: every rank renders for the time; disjoint blocks, recorded in the header
mpi 2 "$snell" render "$scene" "${opts[@]}" --seconds 1 -o timed.exr; rc=$?
spp=$(field timed.exr spp)
[ $rc -eq 0 ] && [ "${spp:-0}" -ge 2 ] && pass || fail "--seconds: exit $rc, spp ${spp:-none}"
grep -a -q "snell:sampleRanges" timed.exr && grep -a -q " 2147483647+" timed.exr && pass ||
    fail "--seconds: the header lacks rank 1's block"
"$snell" merge timed.exr timed.exr -o x.exr -q 2> err.txt
[ $? -eq 1 ] && grep -q "overlap" err.txt && pass || fail "merge of a --seconds image with itself: $(cat err.txt)"
fi

# ---- failures: a clear message from rank 0, non-zero exit, never an image
rm -f fail.exr
mpi 1 "$snell" render "$scene" "${opts[@]}" --spp 4 -o fail.exr : -np 1 "$snell" render "$scene" "${opts[@]}" --spp 4 \
    -o fail.exr --device 99 > out.txt 2> err.txt; rc=$?
[ $rc -eq 3 ] && pass || fail "rank 1 without a device: exit $rc"
grep -q "^snell: rank 1 of 2 (.*): no OpenCL device 99" err.txt && pass || fail "no-device message: $(cat err.txt)"
ls fail.exr* > /dev/null 2>&1 && fail "a failed job wrote $(ls fail.exr*)" || pass
[ -n "$quick" ] && { echo "$passes passed, $fails failed (quick)"; [ $fails -eq 0 ]; exit; }
mpi 2 "$snell" render missing.json -q > out.txt 2> err.txt; rc=$?
[ $rc -eq 1 ] && grep -q "^snell: missing.json" err.txt && pass || fail "missing scene: exit $rc: $(cat err.txt)"
mpi 1 "$snell" render "$scene" "${opts[@]}" --spp 4 -o fail.exr : -np 1 "$snell" render "$scene" "${opts[@]}" --spp 4 \
    -o fail.exr --seed 9 > out.txt 2> err.txt; rc=$?
[ $rc -eq 1 ] && grep -q "rank 1 of 2 .*renders another image than rank 0" err.txt && pass ||
    fail "ranks with other seeds: exit $rc: $(cat err.txt)"
ls fail.exr* > /dev/null 2>&1 && fail "a refused job wrote $(ls fail.exr*)" || pass
mpi 1 "$snell" render "$scene" "${opts[@]}" --spp 4 -o fail.exr : -np 1 "$snell" render "$scene" "${opts[@]}" --spp 4 \
    -o fail.exr --integrator path > out.txt 2> err.txt; rc=$?
[ $rc -eq 1 ] && grep -q "rank 1 of 2 .*renders another image than rank 0 (.*integrator path" err.txt && pass ||
    fail "ranks with other integrators: exit $rc: $(cat err.txt)"

# a killed rank: the job ends (no hang), rank 0 says so, no image
# mpirun's kill timeout (SIGTERM that long after Ctrl-C or a rank's death, SIGKILL as long again)
# is 1 s by default: on 2 loaded cores a pass in flight outlasts it, and SIGKILL wins (no message,
# no image). These two cases give the ranks 5 s.
export OMPI_MCA_odls_base_sigkill_timeout=5
rank_pid() { # MPIRUN_PID RANK: the pid of that rank (a child of mpirun)
    local p
    for p in $(pgrep -P "$1"); do
        tr '\0' '\n' < "/proc/$p/environ" 2> /dev/null | grep -qx "OMPI_COMM_WORLD_RANK=$2" && echo "$p" && return
    done
}
long=(-q --width 64 --height 48 --spp 100000000)
rm -f ready
SNELL_READY_FILE=ready spawn "$mpiexec" --oversubscribe -np 2 "$snell" render "$scene" "${long[@]}" -o killed.exr > out.txt 2> err.txt
mp=$pid
# both ranks rendering (two "render" lines), then rank 1 is killed
for _ in $(seq 2400); do [ "$(grep -cx render ready 2> /dev/null)" = 2 ] && break; kill -0 $mp 2> /dev/null || break; sleep 0.05; done
victim=$(rank_pid $mp 1)
[ -n "$victim" ] && kill -KILL "$victim"
# no hang: the job must end within 30 s (polled, so no helper process outlives the test)
for _ in $(seq 300); do kill -0 $mp 2> /dev/null || break; sleep 0.1; done
hung=0
kill -0 $mp 2> /dev/null && hung=1 && kill -KILL $mp
wait $mp; rc=$?
[ -n "$victim" ] && [ $rc -ne 0 ] && [ $hung -eq 0 ] && pass || fail "killed rank: exit $rc, hung $hung (pid ${victim:-none})"
grep -q "^snell: rank 0 of 2: the MPI job is being terminated .* no image written" err.txt && pass ||
    fail "killed rank: no message from rank 0: $(cat err.txt)"
ls killed.exr* > /dev/null 2>&1 && fail "a killed job wrote $(ls killed.exr*)" || pass

# ---- Ctrl-C (mpirun passes it to the ranks as SIGTERM): the image so far, its true spp
rm -f ready
SNELL_READY_FILE=ready spawn "$mpiexec" --oversubscribe -np 2 "$snell" render "$scene" "${long[@]}" -o int.exr > out.txt 2> err.txt
mp=$pid
for _ in $(seq 2400); do [ "$(grep -cx render ready 2> /dev/null)" = 2 ] && break; kill -0 $mp 2> /dev/null || break; sleep 0.05; done
kill -INT $mp
reap_one $mp
spp=$(field int.exr spp)
[ "${spp:-0}" -gt 0 ] && [ "${spp:-0}" -lt 100000000 ] && pass || fail "Ctrl-C: spp ${spp:-none}: $(cat err.txt)"
ls ./*.tmp.* > /dev/null 2>&1 && fail "temporary files left: $(ls)" || pass

finish
