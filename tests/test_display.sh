#!/usr/bin/env bash
# test_display.sh SNELL EXR_PROBE SCENES_DIR FAKE_TEV [MPIEXEC] — issue 26's --display-server against
# tests/fake_tev.c, a viewer that speaks tev's protocol and reassembles the image: the last frame
# equals the EXR bit for bit and every tile of it arrived (render, adaptive, reference fresh and
# resumed, an MPI job's rank 0); a viewer that dies mid-render (the render goes on and reconnects
# to the next one), one that accepts and never reads (the render ends, in bounded time), a port
# with nothing listening (one notice), a bad HOST:PORT (a usage error before the work).
scenes=$(realpath "$3") fake=$(realpath "$4") mpiexec=${5:-}
. "$(dirname "$0")/preamble.sh"
scene="$scenes/cornell.json"
size=(--width 200 --height 150)

# viewer PORTFILE MODE ARGS...: starts fake_tev ($viewer) and waits for its port ($port)
viewer() {
    local file=$1 n=0
    rm -f "$file"
    spawn "$fake" "$@" > "$file.out" 2>&1
    viewer=$pid
    while [ ! -s "$file" ]; do
        if ! kill -0 "$viewer" 2> /dev/null || [ $n -gt 1200 ]; then fail "fake_tev did not start: $(cat "$file.out")"; return 1; fi
        sleep 0.05
        n=$((n + 1))
    done
    port=$(cat "$file")
}
# viewed NAME PORTFILE: the viewer ($viewer) found its last image equal to the EXR
viewed() {
    reap_one "$viewer" 60
    if [ "$rc" -eq 0 ] && grep -q "equals" "$2.out"; then pass; echo "$1: $(cat "$2.out")"
    else fail "$1: fake_tev exit $rc: $(cat "$2.out")"; fi
}

# ---- the last frame is the image, and every tile arrived
viewer p1 view one.exr || exit 1
check "render" 0 "" "$snell" render "$scene" "${size[@]}" --spp 64 -o one.exr --display-server "127.0.0.1:$port"
viewed "render" p1
# width and height not multiples of 128, one sample (no variance), a 1x1 image
viewer p2 view odd.exr || exit 1
check "render 1 spp" 0 "" "$snell" render "$scene" -q --width 131 --height 257 --spp 1 -o odd.exr \
    --display-server "localhost:$port"
viewed "131x257, 1 spp" p2
# one frame: R, G, B of its 6 tiles, and no relative error (zero at 1 spp: the tiles a fresh image holds)
grep -q "1 CreateImage, 18 UpdateImage, 0 CloseImage" p2.out && pass || fail "1 spp: not 18 tiles: $(cat p2.out)"
viewer p3 view tiny.exr || exit 1
check "render 1x1" 0 "" "$snell" render "$scene" -q --width 1 --height 1 --spp 3 -o tiny.exr --display-server "127.0.0.1:$port"
viewed "1x1" p3
# adaptive: the spp channel is each pixel's count
viewer p4 view ad.exr || exit 1
check "adaptive" 0 "" "$snell" render "$scene" -q --width 64 --height 48 --adaptive --spp 40 -o ad.exr \
    --display-server "127.0.0.1:$port"
viewed "adaptive" p4
# interrupted: the image so far is the last frame
viewer p5 view int.exr || exit 1
spawn env SNELL_READY_FILE=ready5 "$snell" render "$scene" -q "${size[@]}" --seconds 60 -o int.exr \
    --display-server "127.0.0.1:$port"
r=$pid
wait_stage ready5 "display connected" "$r" && wait_stage ready5 render "$r" && kill -INT "$r"
reap_one "$r" 60
[ "$rc" -eq 130 ] && pass || fail "interrupted render: exit $rc"
viewed "interrupted" p5

# ---- reference (fresh, then resumed: the frames hold the file's samples too) and converge
viewer p10 view ref.exr || exit 1
check "reference" 0 "" "$snell" reference "$scene" -q --width 100 --height 80 --spp 8 -o ref.exr --display-server "127.0.0.1:$port"
viewed "reference" p10
viewer p11 view ref.exr || exit 1
check "reference resumed" 0 "" "$snell" reference "$scene" -q --width 100 --height 80 --spp 24 -o ref.exr \
    --display-server "127.0.0.1:$port"
viewed "reference resumed" p11
viewer p12 view - || exit 1
check "converge" 0 "" "$snell" converge "$scene" -q --width 100 --height 80 --spp 16 --compare-precision \
    --display-server "127.0.0.1:$port"
reap_one "$viewer" 60
[ "$rc" -eq 0 ] && grep -q "last image 'cornell.json double 16 spp' (100x80, 4 channels)" p12.out && pass ||
    fail "converge: fake_tev exit $rc: $(cat p12.out)"

# ---- an MPI job: rank 0 streams the job's image (uniform and adaptive)
if [ -n "$mpiexec" ] && [ -x "$mpiexec" ]; then
    export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_plm=isolated OMPI_MCA_btl=self,vader \
        OMPI_MCA_btl_vader_single_copy_mechanism=none ASAN_OPTIONS="${ASAN_OPTIONS:+$ASAN_OPTIONS:}detect_leaks=0"
    for mode in "" --adaptive; do
        viewer p13 view mpi.exr || exit 1
        check "mpi $mode" 0 "" timeout 120 "$mpiexec" --oversubscribe -np 2 "$snell" render "$scene" -q --width 160 \
            --height 120 --spp 48 $mode -o mpi.exr --display-server "127.0.0.1:$port"
        viewed "mpirun -np 2 $mode" p13
    done
    check "mpi bad address" 2 "cannot resolve" timeout 120 "$mpiexec" --oversubscribe -np 2 "$snell" render "$scene" \
        -q --spp 1 -o mpibad.exr --display-server no.such.host.invalid:14158
else
    echo "no mpiexec: the MPI case is skipped"
fi

# ---- a viewer that dies mid-render: the render goes on, and streams to the next one
viewer p6 die 3 || exit 1
spawn env SNELL_READY_FILE=ready6 "$snell" render "$scene" "${size[@]}" --seconds 8 -o die.exr \
    --display-server "127.0.0.1:$port" 2> die.err
r=$pid
first=$viewer
reap_one "$first" 60
viewer p7 view die.exr "$port" || exit 1 # the same port: the render reconnects
reap_one "$r" 60
[ "$rc" -eq 0 ] && pass || fail "render with a viewer that died: exit $rc"
viewed "reconnected after a viewer died" p7
grep -q "display server 127.0.0.1:$port: the connection was lost" die.err && grep -q "$port: connected" die.err && pass ||
    fail "no notices of the lost and the new connection: $(cat die.err)"

# ---- a viewer that accepts and never reads: the render ends, in bounded time
viewer p8 never || exit 1
t0=$(date +%s.%N)
check "never-reading viewer" 0 "took no bytes" "$snell" render "$scene" --width 800 --height 600 --spp 8 -o never.exr \
    --display-server "127.0.0.1:$port"
t1=$(date +%s.%N)
kill "$viewer" 2> /dev/null
reap_one "$viewer" 10
[ "$(field never.exr spp)" = 8 ] && pass || fail "never-reading viewer: $("$probe" never.exr 2>&1)"
awk -v a="$t0" -v b="$t1" 'BEGIN { exit !(b - a < 60) }' && pass || fail "never-reading viewer: $t0 .. $t1"

# ---- nothing listening: one notice, the render goes on
viewer p9 never || exit 1 # a port that was free a moment ago, and is again
kill "$viewer"
reap_one "$viewer" 10
check "nothing listening" 0 "the render goes on" "$snell" render "$scene" "${size[@]}" --spp 8 -o none.exr \
    --display-server "127.0.0.1:$port"
n=$(grep -c "display server" err.txt)
[ "$n" -eq 1 ] && [ "$(field none.exr spp)" = 8 ] && pass || fail "nothing listening: $n notices: $(cat err.txt)"

# ---- a bad HOST:PORT: a usage error before the work (no output)
for bad in localhost localhost: :14158 localhost:0 localhost:65536 localhost:x1 "[::1:14158" no.such.host.invalid:14158; do
    check "bad address $bad" 2 "display-server" "$snell" render "$scene" --spp 1 -o bad.exr --display-server "$bad"
    [ ! -e bad.exr ] && pass || fail "bad address $bad: an image was written"
done
check "reference bad address" 2 "display-server" "$snell" reference "$scene" --spp 1 -o bad.exr --display-server x
check "converge bad address" 2 "display-server" "$snell" converge "$scene" --spp 4 --display-server x:
check "help" 0 "display-server HOST:PORT" "$snell" render --help

finish
