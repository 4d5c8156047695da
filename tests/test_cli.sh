#!/usr/bin/env bash
# test_cli.sh SNELL EXR_PROBE SCENES_DIR [SANITIZED] — the command line as a user meets it: every
# class of bad input gets its own message and exit 1 and writes no file; usage errors exit 2; a
# render writes its EXR and PNG; signals save the image so far and exit 128 + the signal; what can
# fail late (memory, disk) is found before the render. SANITIZED (1 under ASan, whose shadow
# memory a ulimit -v cannot hold) skips the memory-limit cases.
scenes=$(realpath "$3") sanitized=${4:-0}
. "$(dirname "$0")/preamble.sh"
mounts=()
cleanup() { for m in "${mounts[@]}"; do umount "$m"; done; }

# A valid scene, then variants with one thing wrong.
base='{"camera": {"position": [0, 0, 4], "look_at": [0, 0, 0], "fov": 40},
 "image": {"width": 8, "height": 6}, "render": {"spp": 2},
 "materials": {"m": {"type": "diffuse", "color": [0.5, 0.5, 0.5]}, "e": {"type": "emitter", "emission": [1, 1, 1]}},
 "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "m"},
             {"type": "sphere", "center": [0, 3, 0], "radius": 1, "material": "e"}]}'

# expect_bad NAME EXPECTED_MESSAGE_PART SCENE_TEXT
expect_bad() {
    local name=$1 want=$2 text=$3
    printf '%s' "$text" > "$name.json"
    rm -f "$name.exr"
    "$snell" render "$name.json" -q > out.txt 2> err.txt
    local rc=$?
    local msg; msg=$(cat err.txt)
    if [ $rc -ne 1 ]; then fail "$name: exit $rc, expected 1 ($msg)"; return; fi
    case "$msg" in *"$want"*) ;; *) fail "$name: message '$msg' lacks '$want'"; return ;; esac
    case "$msg" in "snell: $name.json"*) ;; *) fail "$name: message does not name the file: '$msg'"; return ;; esac
    if [ "$(wc -l < err.txt)" -ne 1 ]; then fail "$name: message is not one line: '$msg'"; return; fi
    if ls "$name".exr* > /dev/null 2>&1; then fail "$name: wrote an output file"; return; fi
    pass
}

sub() { printf '%s' "$base" | sed "$1"; }

expect_bad syntax "syntax.json:2:" '{"camera": {"position": [0, 0, 4],
  "look_at": [0 0 0]}}'
expect_bad truncated "truncated.json:" '{"camera": {'
expect_bad not_object "the top level must be an object" '[1, 2, 3]'
expect_bad unknown_top 'unkown: unknown key' "$(sub 's/"render"/"unkown": 1, "render"/')"
expect_bad unknown_key 'objects[0].radiuss: unknown key' "$(sub 's/"radius": 1, "material": "m"/"radiuss": 1, "material": "m"/')"
expect_bad neg_radius 'objects[0].radius: must be a finite number > 0, got -1' "$(sub 's/"radius": 1, "material": "m"/"radius": -1, "material": "m"/')"
expect_bad zero_radius 'objects[0].radius: must be a finite number > 0, got 0' "$(sub 's/"radius": 1, "material": "m"/"radius": 0, "material": "m"/')"
expect_bad nan_value 'nan_value.json:' "$(sub 's/"fov": 40/"fov": NaN/')"
expect_bad inf_value 'inf_value.json:' "$(sub 's/"fov": 40/"fov": Infinity/')"
expect_bad overflow 'overflow.json:' "$(sub 's/"fov": 40/"fov": 1e999/')"
expect_bad huge 'camera.position[0]: magnitude' "$(sub 's/"position": \[0, 0, 4\]/"position": [1e308, 0, 4]/')"
expect_bad unknown_material 'objects[0].material: unknown material "nope"' "$(sub 's/"material": "m"/"material": "nope"/')"
expect_bad unknown_mat_type 'materials.m.type: unknown material type "metal"' "$(sub 's/"type": "diffuse"/"type": "metal"/')"
expect_bad unknown_obj_type 'objects[0].type: unknown object type "cube"' "$(sub 's/"type": "sphere", "center": \[0, 0, 0\]/"type": "cube", "center": [0, 0, 0]/')"
expect_bad width_zero 'image.width: must be an integer in 1..16384, got 0' "$(sub 's/"width": 8/"width": 0/')"
expect_bad width_huge 'image.width: must be an integer in 1..16384, got 100000' "$(sub 's/"width": 8/"width": 100000/')"
expect_bad width_frac 'image.width: must be an integer' "$(sub 's/"width": 8/"width": 8.5/')"
expect_bad spp_zero 'render.spp: must be an integer in 1..' "$(sub 's/"spp": 2/"spp": 0/')"
expect_bad depth_zero 'render.max_depth: must be an integer in 1..' "$(sub 's/"spp": 2/"spp": 2, "max_depth": 0/')"
expect_bad fov_180 'camera.fov: must be a number of degrees with 0 < fov < 180' "$(sub 's/"fov": 40/"fov": 180/')"
expect_bad up_parallel 'camera.up: must not be parallel' "$(sub 's/"fov": 40/"fov": 40, "up": [0, 0, 1]/')"
expect_bad look_same 'camera.look_at: must differ' "$(sub 's/"look_at": \[0, 0, 0\]/"look_at": [0, 0, 4]/')"
expect_bad zero_vector 'objects[0].normal: must be a non-zero vector' "$(sub 's/"type": "sphere", "center": \[0, 0, 0\], "radius": 1/"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 0]/')"
expect_bad short_vec 'camera.position: must be an array of 3 numbers, got 2 elements' "$(sub 's/"position": \[0, 0, 4\]/"position": [0, 4]/')"
expect_bad wrong_type 'image.height: must be an integer in 1..16384, got "6"' "$(sub 's/"height": 6/"height": "6"/')"
expect_bad neg_color 'materials.m.color[1]: must be a finite number >= 0, got -0.5' "$(sub 's/"color": \[0.5, 0.5, 0.5\]/"color": [0.5, -0.5, 0.5]/')"
# numbers echoed in their shortest exact form, not 17 digits (-0.10000000000000001)
expect_bad neg_tenth 'materials.m.color[1]: must be a finite number >= 0, got -0.1' "$(sub 's/"color": \[0.5, 0.5, 0.5\]/"color": [0.5, -0.1, 0.5]/')"
# an integer setting takes any JSON number with an integral value, in a scene file as on the
# command line (spp 2e0 and width 8.0 render below); a fraction is refused
expect_bad spp_fraction 'render.spp: must be an integer in 1..4294967295, got 2.5' "$(sub 's/"spp": 2/"spp": 2.5/')"
expect_bad duplicate 'duplicate' "$(sub 's/"spp": 2/"spp": 2, "spp": 3/')"
expect_bad missing_camera 'camera: missing' '{"image": {"width": 8, "height": 6}}'
expect_bad emitter_no_emission 'materials.e.emission: missing' "$(sub 's/"type": "emitter", "emission": \[1, 1, 1\]/"type": "emitter"/')"
expect_bad frustum_zero 'radius_from and radius_to must not both be 0' "$(sub 's/"type": "sphere", "center": \[0, 0, 0\], "radius": 1/"type": "frustum", "from": [0, 0, 0], "to": [0, 1, 0], "radius_from": 0, "radius_to": 0/')"
expect_bad cyl_zero_len 'objects[0].to: must differ from "from"' "$(sub 's/"type": "sphere", "center": \[0, 0, 0\], "radius": 1/"type": "cylinder", "from": [0, 1, 0], "to": [0, 1, 0], "radius": 1/')"
rm -f nan.json

# A missing scene file.
"$snell" render missing.json -q 2> err.txt; rc=$?
if [ $rc -eq 1 ] && grep -q "missing.json" err.txt; then pass; else fail "missing file: exit $rc: $(cat err.txt)"; fi

# A scene path that is a FIFO or a device: refused at once (opening a FIFO used to wait forever).
mkfifo pipe.json
for cmd in render info; do
    timeout 10 "$snell" $cmd pipe.json -q -o pipe.exr 2> err.txt; rc=$?
    if [ $rc -eq 1 ] && grep -qx "snell: pipe.json: is a FIFO, not a regular file (a scene is read from a file, not a pipe or a device)" err.txt; then
        pass
    else
        fail "$cmd of a FIFO: exit $rc: $(cat err.txt)"
    fi
done
timeout 10 "$snell" render /dev/null -q -o null.exr 2> err.txt; rc=$?
[ $rc -eq 1 ] && grep -q "^snell: /dev/null: is a character device, not a regular file" err.txt && pass || fail "/dev/null: exit $rc: $(cat err.txt)"
mkfifo pipe.exr
timeout 10 "$snell" compare pipe.exr pipe.exr 2> err.txt; rc=$?
[ $rc -eq 1 ] && grep -q "cannot read pipe.exr: is a FIFO, not a regular file" err.txt && pass || fail "compare of a FIFO: exit $rc: $(cat err.txt)"
rm -f pipe.json pipe.exr
ls pipe.exr* null.exr* > /dev/null 2>&1 && fail "a refused FIFO left files: $(ls)" || pass

# Usage errors exit 2; help and version exit 0.
printf '%s' "$base" > ok.json
for args in "render" "render ok.json --spp 0" "render ok.json --spp abc" "render ok.json --bogus" "frobnicate" "" "render ok.json --precision half"; do
    # shellcheck disable=SC2086
    "$snell" $args > /dev/null 2>&1; rc=$?
    if [ $rc -eq 2 ]; then pass; else fail "'snell $args': exit $rc, expected 2"; fi
done
for args in "--help" "render --help" "--version" "devices --help"; do
    # shellcheck disable=SC2086
    "$snell" $args > help.txt 2>&1; rc=$?
    if [ $rc -eq 0 ] && [ -s help.txt ]; then pass; else fail "'snell $args': exit $rc"; fi
done
grep -q "usage: snell render" <("$snell" render --help) && pass || fail "render --help lacks usage"
# Numbers on the command line follow the scene file's syntax; integer ranges print as integers.
sub 's/"spp": 2/"spp": 2e0/; s/"width": 8/"width": 8.0/' > integral.json
"$snell" render integral.json -q -o integral.exr && [ -s integral.exr ] && pass || fail "spp 2e0, width 8.0: not rendered"
"$snell" render ok.json -q -o integral.exr --spp 1e1 --width 8.0 && pass || fail "--spp 1e1 --width 8.0 refused"
for v in 0x10 1.5 +16 ' 16' inf; do
    "$snell" render ok.json -q -o num.exr --spp "$v" 2> err.txt; rc=$?
    if [ $rc -eq 2 ] && grep -qx "snell render: --spp: expected an integer in 1..4294967295, got '$v'" err.txt; then pass
    else fail "--spp '$v': exit $rc: $(cat err.txt)"; fi
done
"$snell" render ok.json -q -o num.exr --seconds 0x1p-3 2> err.txt; rc=$?
[ $rc -eq 2 ] && grep -q "expected a number in 0.001..1000000000, got '0x1p-3'" err.txt && pass || fail "--seconds hex: exit $rc: $(cat err.txt)"
[ ! -e num.exr ] && pass || fail "a refused number rendered num.exr"

# Inputs are never overwritten: an output that is the scene, or two outputs that are one file, is a
# usage error before any work (exit 2, one line naming both); by device and inode where the file
# exists, by resolved path where it does not.
# expect_usage NAME PATTERN ARGS...: exit 2, one line matching PATTERN, nothing written
expect_usage() {
    local name=$1 want=$2
    shift 2
    cp ok.json keep.json
    "$snell" "$@" > out.txt 2> err.txt; rc=$?
    if [ $rc -eq 2 ] && grep -qx -- "$want" err.txt && [ "$(wc -l < err.txt)" -eq 1 ] && cmp -s ok.json keep.json &&
        ! ls x.out* ./*.tmp.* > /dev/null 2>&1; then
        pass
    else
        fail "$name: exit $rc: $(cat err.txt) $(ls)"
    fi
    cp keep.json ok.json
}
expect_usage "-o the scene" "snell render: -o ok.json is the same file as the scene ok.json: an output must not overwrite an input" \
    render ok.json -q -o ok.json
expect_usage "--png the scene" "snell render: --png ./ok.json is the same file as the scene ok.json: an output must not overwrite an input" \
    render ok.json -q -o y.exr --png ./ok.json
ln ok.json hard.json
expect_usage "-o a hard link to the scene" "snell render: -o hard.json is the same file as the scene ok.json: an output must not overwrite an input" \
    render ok.json -q -o hard.json
rm -f hard.json
expect_usage "-o and --png one file" "snell render: --png x.out is the same file as -o x.out: give each output its own path" \
    render ok.json -q -o x.out --png x.out
mkdir -p sub
expect_usage "-o and --png one file, spelled apart" "snell render: --png sub/../x.out is the same file as -o ./x.out: give each output its own path" \
    render ok.json -q -o ./x.out --png sub/../x.out
cp ok.json weird.exr
"$snell" render weird.exr -q 2> err.txt; rc=$?
[ $rc -eq 2 ] && grep -qx "snell render: the default output weird.exr is the same file as the scene weird.exr: an output must not overwrite an input (choose the output with -o)" err.txt &&
    cmp -s ok.json weird.exr && pass || fail "a scene named weird.exr: exit $rc: $(cat err.txt)"
rm -f weird.exr
# An output's name says its format: -o o.png (EXR data) and --png p.exr are refused.
expect_usage "-o o.png" "snell render: -o o.png: -o writes an OpenEXR image (a PNG preview is --png); give it a .exr name" \
    render ok.json -q -o o.png
expect_usage "--png p.EXR" "snell render: --png p.EXR: --png writes a PNG preview; give it a .png name" \
    render ok.json -q -o y.exr --png p.EXR
# Empty paths are usage errors, before rendering.
expect_usage "-o ''" "snell render: -o: expected a path, got an empty string" render ok.json -q -o ""
expect_usage "--png ''" "snell render: --png: expected a path, got an empty string" render ok.json -q --png ""
expect_usage "--output=" "snell render: -o: expected a path, got an empty string" render ok.json -q --output=
ls o.png p.EXR y.exr > /dev/null 2>&1 && fail "refused outputs were written: $(ls)" || pass
# --exposure without --png changes nothing: a warning says so.
"$snell" render ok.json -q -o exposure.exr --exposure 2 2> err.txt; rc=$?
[ $rc -eq 0 ] && grep -qx "snell render: warning: --exposure has no effect without --png" err.txt && pass ||
    fail "--exposure without --png: exit $rc: $(cat err.txt)"

# Unwritable output: a clear message, exit 1, nothing rendered.
"$snell" render ok.json -q -o /nonexistent-dir/x.exr 2> err.txt; rc=$?
if [ $rc -eq 1 ] && grep -q "cannot write /nonexistent-dir/x.exr" err.txt; then pass; else fail "unwritable: exit $rc: $(cat err.txt)"; fi
# expect_unwritable WHAT REASON ARGS...: exit 1 before rendering, "cannot write PATH: REASON", no file.
expect_unwritable() {
    local what=$1 reason=$2
    shift 2
    "$snell" render ok.json -q "$@" 2> err.txt; rc=$?
    if [ $rc -eq 1 ] && grep -q "^snell: cannot write .*: $reason\$" err.txt && [ "$(wc -l < err.txt)" -eq 1 ]; then
        pass
    else
        fail "$what: exit $rc: $(cat err.txt)"
    fi
}
mkdir -p outdir
touch plainfile
expect_unwritable "-o an existing directory" "Is a directory" -o outdir
expect_unwritable "--png an existing directory" "Is a directory" -o ok_dir.exr --png outdir
expect_unwritable "-o under a regular file" "Not a directory" -o plainfile/x.exr
ls ok_dir.exr* outdir/* > /dev/null 2>&1 && fail "unwritable outputs left files: $(ls)" || pass
# Issue 24: outputs replace only regular files. A device, FIFO or socket is refused (exit 1, before
# the render) and left as it is (as root, -o /dev/null used to replace the device node with an EXR);
# a symbolic link is written through to its target (the link stays a link; a dangling one's target
# is created); a file with other hard links is refused; a replaced file keeps its mode.
for dev in /dev/null /dev/full; do
    expect_unwritable "-o $dev" "it is a character device, not a regular file (outputs replace only regular files)" -o "$dev"
    [ -c "$dev" ] && pass || fail "$dev is no longer a character device: $(ls -l "$dev")"
done
mkfifo fifo.exr fifo.png
timeout 20 "$snell" render ok.json -q -o fifo.exr 2> err.txt; rc=$?
[ $rc -eq 1 ] && grep -qx "snell: cannot write fifo.exr: it is a FIFO, not a regular file (outputs replace only regular files)" err.txt &&
    [ -p fifo.exr ] && pass || fail "-o a FIFO: exit $rc: $(cat err.txt) $(ls -l fifo.exr)"
expect_unwritable "--png a FIFO" "it is a FIFO, not a regular file (outputs replace only regular files)" -o fifo_ok.exr --png fifo.png
rm -f fifo.exr fifo.png fifo_ok.exr
python3 -c 'import socket, sys; s = socket.socket(socket.AF_UNIX); s.bind(sys.argv[1])' sock.exr 2> /dev/null &&
    expect_unwritable "-o a socket" "it is a socket, not a regular file (outputs replace only regular files)" -o sock.exr
rm -f sock.exr
mkdir -p targets
echo old > targets/real.exr
ln -s targets/real.exr link.exr
ln -s targets/new.png dangling.png
"$snell" render ok.json -q -o link.exr --png dangling.png 2> err.txt; rc=$?
if [ $rc -eq 0 ] && [ -L link.exr ] && [ "$(readlink link.exr)" = targets/real.exr ] && [ "$(field targets/real.exr spp)" = 2 ] &&
    [ -L dangling.png ] && [ -s targets/new.png ] && ! ls targets/*.tmp.* ./*.tmp.* > /dev/null 2>&1; then
    pass
else
    fail "outputs through symbolic links: exit $rc: $(cat err.txt) $(ls -l . targets)"
fi
echo old > linked.exr
ln linked.exr other-name.exr
expect_unwritable "-o a file with two hard links" "it has 2 hard links, which replacing it would break (remove it or choose another path)" -o linked.exr
[ "$(cat other-name.exr)" = old ] && pass || fail "a refused hard-linked output changed"
rm -f linked.exr other-name.exr
echo old > private.exr
chmod 600 private.exr
"$snell" render ok.json -q -o private.exr 2> err.txt; rc=$?
[ $rc -eq 0 ] && [ "$(stat -c %a private.exr)" = 600 ] && [ "$(field private.exr spp)" = 2 ] && pass ||
    fail "a replaced file's mode: exit $rc, mode $(stat -c %a private.exr): $(cat err.txt)"
# A read-only directory: root writes anywhere, so as root the render runs as nobody (setpriv).
mkdir -p readonly
chmod 555 readonly
as_user=()
if [ "$(id -u)" -eq 0 ]; then
    chmod 755 "$work"
    chmod 644 ok.json
    as_user=(setpriv --reuid=65534 --regid=65534 --clear-groups)
    command -v setpriv > /dev/null && "${as_user[@]}" "$snell" --version > /dev/null 2>&1 || as_user=(skip)
fi
if [ "${as_user[0]:-}" = skip ]; then
    echo "note: read-only directory case skipped (root, and nobody cannot run $snell through setpriv)"
else
    "${as_user[@]}" "$snell" render ok.json -q -o readonly/x.exr 2> err.txt; rc=$?
    if [ $rc -eq 1 ] && grep -q "^snell: cannot write readonly/x.exr: Permission denied$" err.txt; then pass; else fail "read-only dir: exit $rc: $(cat err.txt)"; fi
fi

# Found before the render, where it can be known: a full disk (free space against the largest file
# the image can become) and host memory (the image is allocated first). A tmpfs of 1 MiB stands
# for the disk (mounting needs root).
mkdir -p small
if [ "$(id -u)" -eq 0 ] && mount -t tmpfs -o size=1m snell-test small 2> /dev/null; then
    mounts+=("$work/small")
    "$snell" render ok.json -o small/x.exr --width 512 --height 512 2> err.txt; rc=$?
    if [ $rc -eq 3 ] && grep -qx "snell: cannot write small/x.exr: its file system has 1.0 MiB free, and the image needs up to 9.1 MiB" err.txt &&
        [ "$(wc -l < err.txt)" -eq 1 ] && [ -z "$(ls small)" ]; then
        pass
    else
        fail "a full disk: exit $rc: $(cat err.txt) $(ls small)"
    fi
    # room at the start, none at the end (the disk fills during the render): exit 3, the error,
    # no success summary, no temporary file
    umount small && mounts=() && mount -t tmpfs -o size=4m snell-test small && mounts+=("$work/small")
    rm -f ready
    SNELL_READY_FILE=ready spawn "$snell" render ok.json -o small/y.exr --png small/y.png --width 256 --height 256 \
        --seconds 3 2> err.txt
    wait_stage ready render $pid
    dd if=/dev/zero of=small/fill bs=1M count=8 2> /dev/null
    reap_one $pid
    if [ $rc -eq 3 ] && grep -q "^snell: cannot write small/y\.\(exr\|png\): No space left on device$" err.txt &&
        ! grep -q "^rendered\|^interrupted" err.txt && ! ls small/*.tmp.* > /dev/null 2>&1; then
        pass
    else
        fail "the disk filled during the render: exit $rc: $(cat err.txt) $(ls small)"
    fi
    umount small && mounts=()
else
    echo "note: the full-disk cases skipped (mounting a tmpfs needs root)"
fi
if [ "$sanitized" = 1 ]; then
    echo "note: the memory-limit cases skipped (ASan's shadow memory does not fit under ulimit -v)"
else
    (ulimit -v 2000000; "$snell" render ok.json -q -o huge.exr --width 16384 --height 16384 2> err.txt); rc=$?
    if [ $rc -eq 3 ] && grep -qx "snell: out of memory: the 16384x16384 image needs 9216.0 MiB of host memory" err.txt &&
        [ ! -e huge.exr ]; then
        pass
    else
        fail "a host image past the memory limit: exit $rc: $(cat err.txt)"
    fi
    # the host image (with its variance layer, 1.5 GiB; sobol's odd layer would make it 2.25) fits, the device
    # buffers (4 GiB) do not: PoCL used to abort (an assertion, 134); and the check comes before the
    # kernel build, which under the limit with nothing cached ran LLVM out of memory (also 134)
    mkdir -p cold-cache
    (ulimit -v 2000000; POCL_CACHE_DIR=$work/cold-cache "$snell" render ok.json -q -o huge.exr --width 8192 --height 8192 \
        --sampler independent 2> err.txt); rc=$?
    if [ $rc -eq 3 ] && grep -q "^snell: out of memory: the render needs 4096.0 MiB of device memory on .*, more than it may allocate now" err.txt &&
        [ "$(wc -l < err.txt)" -eq 1 ] && [ ! -e huge.exr ]; then
        pass
    else
        fail "device buffers past the memory limit: exit $rc: $(cat err.txt)"
    fi
fi

# No OpenCL platform (no ICD registered): a clear message and exit 3, for render and devices.
mkdir -p no-icd
OCL_ICD_VENDORS="$PWD/no-icd" "$snell" render ok.json -q -o noicd.exr 2> err.txt; rc=$?
if [ $rc -eq 3 ] && grep -q "^snell: no OpenCL platform found .*install an ICD such as pocl-opencl-icd$" err.txt && [ ! -e noicd.exr ]; then
    pass
else
    fail "no ICD (render): exit $rc: $(cat err.txt)"
fi
OCL_ICD_VENDORS="$PWD/no-icd" "$snell" devices > /dev/null 2> err.txt; rc=$?
if [ $rc -eq 3 ] && grep -q "no OpenCL platform found" err.txt; then pass; else fail "no ICD (devices): exit $rc: $(cat err.txt)"; fi

# devices lists at least one device with an index.
if "$snell" devices | grep -q '\[0\]'; then pass; else fail "devices lists no device"; fi
"$snell" render ok.json -q --device 99 2> err.txt; rc=$?
if [ $rc -eq 3 ] && grep -q "no OpenCL device 99" err.txt; then pass; else fail "--device 99: exit $rc: $(cat err.txt)"; fi

# A render writes the EXR (default name in the current directory) and the PNG, and a summary line.
"$snell" render ok.json --png ok.png 2> err.txt; rc=$?
if [ $rc -eq 0 ] && [ -s ok.exr ] && [ -s ok.png ]; then pass; else fail "render: exit $rc, files: $(ls)"; fi
grep -q "^rendered 2 spp at 8x6" err.txt && pass || fail "no summary line: $(cat err.txt)"
"$probe" ok.exr | grep -q "width=8 height=6 spp=2 " && pass || fail "EXR header: $("$probe" ok.exr)"
ls ./*.tmp.* > /dev/null 2>&1 && fail "temporary files left behind: $(ls)" || pass

# Overrides reach the image.
"$snell" render ok.json -q -o big.exr --width 16 --height 4 --spp 3 --seed 7; rc=$?
"$probe" big.exr | grep -q "width=16 height=4 spp=3 seed=7 " && pass || fail "overrides: exit $rc $("$probe" big.exr)"

# --seconds renders for the time and reports what it did.
"$snell" render ok.json -q -o timed.exr --seconds 1.5; rc=$?
spp=$("$probe" timed.exr | sed -n 's/.*spp=\([0-9]*\) .*/\1/p')
if [ $rc -eq 0 ] && [ "${spp:-0}" -gt 2 ]; then pass; else fail "--seconds: exit $rc, spp ${spp:-none}"; fi

# Ctrl-C: finishes the pass, writes the image so far with its true spp, exits 130. Each process
# that gets a signal is started by spawn (default dispositions) with SNELL_READY_FILE, and the
# signal waits for its stage "render" (the first pass about to be launched), not for a sleep.
big=$(printf '%s' "$base" | sed 's/"width": 8, "height": 6/"width": 64, "height": 48/')
printf '%s' "$big" > long.json
rm -f ready
SNELL_READY_FILE=ready spawn "$snell" render long.json -q -o long.exr --spp 100000000 --snapshot-every 0.5 2> err.txt
wait_stage ready render $pid
kill -INT $pid
reap_one $pid
spp=$("$probe" long.exr 2>/dev/null | sed -n 's/.*spp=\([0-9]*\) .*/\1/p')
if [ $rc -eq 130 ] && [ "${spp:-0}" -gt 0 ] && [ "${spp:-0}" -lt 100000000 ]; then pass; else fail "SIGINT: exit $rc, spp ${spp:-none}"; fi
ls ./*.tmp.* > /dev/null 2>&1 && fail "temporary files left after SIGINT: $(ls)" || pass

# SIGTERM (kill, timeout, batch schedulers) and SIGHUP are handled as SIGINT is: the image so far,
# its true spp, exit 128 + the signal's number.
for sig in TERM HUP; do
    want=$((128 + $(kill -l $sig)))
    rm -f sig.exr ready
    SNELL_READY_FILE=ready spawn "$snell" render long.json -q -o sig.exr --spp 100000000 2> err.txt
    wait_stage ready render $pid
    kill -$sig $pid
    reap_one $pid
    spp=$("$probe" sig.exr 2>/dev/null | sed -n 's/.*spp=\([0-9]*\) .*/\1/p')
    if [ $rc -eq $want ] && [ "${spp:-0}" -gt 0 ] && [ "${spp:-0}" -lt 100000000 ] &&
        grep -qx "snell: interrupted (SIG$sig): finishing the pass in flight, then writing sig.exr (the same signal again stops at once)" err.txt; then
        pass
    else
        fail "SIG$sig: exit $rc (want $want), spp ${spp:-none}: $(cat err.txt)"
    fi
done
ls ./*.tmp.* > /dev/null 2>&1 && fail "temporary files left after SIGTERM/SIGHUP: $(ls)" || pass

# The first signal is acknowledged at once, while the pass in flight (80000 samples of this small
# image: seconds, even at the packet kernel's rate) still runs; the image then holds that whole pass.
rm -f ready
SNELL_READY_FILE=ready spawn "$snell" render long.json -o ack.exr --spp 100000000 --samples-per-launch 80000 2> err.txt
wait_stage ready render $pid
kill -INT $pid
for _ in $(seq 100); do grep -q "^snell: interrupted (SIGINT)" err.txt && break; sleep 0.05; done
if kill -0 $pid 2> /dev/null && grep -q "^snell: interrupted (SIGINT): finishing the pass in flight, then writing ack.exr" err.txt; then
    pass
else
    fail "no acknowledgement while the pass runs: $(cat err.txt)"
fi
reap_one $pid
spp=$("$probe" ack.exr 2>/dev/null | sed -n 's/.*spp=\([0-9]*\) .*/\1/p')
[ $rc -eq 130 ] && [ "${spp:-0}" -ge 8000 ] && grep -q "^interrupted after $spp spp" err.txt && pass ||
    fail "acknowledged SIGINT: exit $rc, spp ${spp:-none}: $(cat err.txt)"

# A second Ctrl-C during the write ends the process at once, but leaves neither a truncated output
# nor a temporary file: the second signal follows the stage "write sky.exr" (the temporary file
# about to be written; a 2048x2048 EXR and PNG take a while).
printf '%s' '{"camera": {"position": [0, 0, 4], "look_at": [0, 0, 0], "fov": 40},
 "image": {"width": 2048, "height": 2048}, "render": {"spp": 1}, "background": [0.5, 0.7, 1],
 "materials": {}, "objects": []}' > sky.json
rm -f sky.exr sky.png ready
SNELL_READY_FILE=ready spawn "$snell" render sky.json -o sky.exr --png sky.png --spp 100000000 2> err.txt
wait_stage ready render $pid && kill -INT $pid
wait_stage ready "write sky.exr" $pid && kill -INT $pid
reap_one $pid
if [ $rc -eq 130 ] && ! grep -q "^interrupted after" err.txt && ! ls ./*.tmp.* > /dev/null 2>&1 &&
    { [ ! -e sky.exr ] || "$probe" sky.exr > /dev/null; }; then
    pass
else
    fail "second SIGINT during the write: exit $rc, files $(ls sky.*): $(cat err.txt)"
fi
rm -f sky.exr sky.png

# Issue 24: a first signal during the final write (the render already complete) lets the write
# finish, and the summary says the render and its image are complete (it said "interrupted after").
rm -f sky.exr sky.png ready
SNELL_READY_FILE=ready spawn "$snell" render sky.json -o sky.exr --png sky.png --spp 1 2> err.txt
wait_stage ready "write sky.exr" $pid && kill -TERM $pid
reap_one $pid
if [ $rc -eq 143 ] && grep -q "^rendered 1 spp at 2048x2048" err.txt &&
    grep -qx "snell: SIGTERM came during the write: the render was complete, and so is its image" err.txt &&
    [ "$(field sky.exr spp)" = 1 ] && [ -s sky.png ]; then
    pass
else
    fail "SIGTERM during the final write: exit $rc: $(cat err.txt)"
fi
rm -f sky.exr sky.png

# Issue 24: a signal the process started with ignored stays ignored: nohup's SIGHUP, and SIGINT and
# SIGHUP ignored by the parent before exec. The ignored signals go first, then SIGTERM: exit 143
# (a caught SIGHUP or SIGINT would have made it 129 or 130).
# ignored NAME SIGNALS COMMAND...
ignored() {
    local name=$1 sigs=$2
    shift 2
    rm -f ready ign.exr
    SNELL_READY_FILE=ready spawn "$@" render long.json -q -o ign.exr --spp 100000000 2> err.txt
    wait_stage ready render $pid || return
    for sig in $sigs; do kill -$sig $pid; done
    kill -TERM $pid
    reap_one $pid
    if [ $rc -eq 143 ] && grep -qx "snell: interrupted (SIGTERM): finishing the pass in flight, then writing ign.exr (the same signal again stops at once)" err.txt &&
        [ "$(field ign.exr spp)" -gt 0 ] 2> /dev/null; then
        pass
    else
        fail "$name: exit $rc (want 143): $(cat err.txt)"
    fi
}
ignored "nohup" HUP nohup "$snell"
ignored "trap '' HUP INT; exec" "INT HUP" bash -c 'trap "" HUP INT; exec "$0" "$@"' "$snell"
ignored "a background job's SIGINT and SIGQUIT" "INT QUIT" env --ignore-signal=INT,QUIT "$snell"

# Issue 24: the handlers are installed first thing, so a SIGINT during start-up (here with a cold
# kernel cache: the build takes seconds) stops the render with its message, exit 130, no output.
rm -f ready early.exr
SNELL_READY_FILE=ready POCL_CACHE_DIR="$work/cold-cache" spawn "$snell" render long.json -q -o early.exr --spp 100000000 2> err.txt
wait_stage ready signals $pid && kill -INT $pid
reap_one $pid
if [ $rc -eq 130 ] && ! grep -qx render ready &&
    grep -qx "snell: interrupted (SIGINT): stopping before the render starts, writing nothing (the same signal again stops at once)" err.txt &&
    [ ! -e early.exr ] && ! ls ./*.tmp.* > /dev/null 2>&1; then
    pass
else
    fail "SIGINT during start-up: exit $rc, stages $(tr '\n' ' ' < ready): $(cat err.txt)"
fi
rm -rf cold-cache

# Temporary files of killed processes (PATH.tmp.PID) are removed by the next write of PATH when
# their process is gone; nothing else is touched.
dead=$(sh -c 'echo $$')
touch "stale.exr.tmp.$dead" "stale.exr.tmp.$dead.probe" "stale.exr.tmp.$$" "stale.exr.tmp.12ab" "other.exr.tmp.$dead"
mkdir "stale.exr.tmp.$((dead + 1))"
"$snell" render ok.json -q -o stale.exr; rc=$?
if [ $rc -eq 0 ] && [ ! -e "stale.exr.tmp.$dead" ] && [ ! -e "stale.exr.tmp.$dead.probe" ] && [ -e "stale.exr.tmp.$$" ] &&
    [ -e stale.exr.tmp.12ab ] && [ -e "other.exr.tmp.$dead" ] && [ -d "stale.exr.tmp.$((dead + 1))" ]; then
    pass
else
    fail "stale temporary files: exit $rc: $(ls)"
fi
rm -rf stale.exr* other.exr.tmp.*

# snell info on a spheres-only diffuse scene: everything else is left out, and no build option
# enables it.
printf '%s' "$base" | sed 's/"type": "emitter", "emission": \[1, 1, 1\]/"type": "diffuse", "color": [1, 1, 1]/' > spheres.json
"$snell" info spheres.json > info.txt 2>&1; rc=$?
left=$(sed -n 's/^left out: //p' info.txt)
opts=$(sed -n 's/^build options: //p' info.txt)
ok=1
for f in cylinder frustum mirror dielectric emitter emission background; do
    case " $left " in *" $f "*) ;; *) ok=0 ;; esac
done
for d in SN_HAS_CYLINDER SN_HAS_FRUSTUM SN_HAS_MIRROR SN_HAS_DIELECTRIC SN_HAS_EMITTER SN_HAS_EMISSION; do
    case "$opts" in *"$d"*) ok=0 ;; esac
done
case "$opts" in *SN_HAS_SPHERE*SN_HAS_DIFFUSE*) ;; *) ok=0 ;; esac
if [ $rc -eq 0 ] && [ $ok -eq 1 ]; then pass; else fail "snell info: $(cat info.txt)"; fi
"$snell" info spheres.json --no-specialize | grep -q "^left out: nothing" && pass || fail "info --no-specialize leaves something out"

# Issue 24: --stats=json prints one object when the run fails before its statistics: the exit code
# and the error (usage, an unwritable output, a missing device); with the statistics too.
json_check() { # NAME WANT_RC JSON_PATTERN ARGS...
    local name=$1 want=$2 pat=$3
    shift 3
    "$snell" render ok.json -q --stats=json "$@" > out.txt 2> err.txt; rc=$?
    if [ $rc -eq "$want" ] && tail -1 err.txt | grep -q -- "$pat"; then pass; else fail "$name: exit $rc: $(cat err.txt)"; fi
}
json_check "--stats=json, unwritable -o" 1 '^{"exit_code":1,"error":"cannot write /nonexistent-dir/x.exr: No such file or directory","stopped_by":null}$' \
    -o /nonexistent-dir/x.exr
json_check "--stats=json, --device 5" 3 '^{"exit_code":3,"error":"no OpenCL device 5 .*","stopped_by":null}$' -o dev5.exr --device 5
json_check "--stats=json, a usage error" 2 '^{"exit_code":2,"error":"usage error (its message is on the line above)","stopped_by":null}$' \
    -o u.exr --spp 0
json_check "--stats=json, a render" 0 '"stopped_by":"spp","exit_code":0,"error":null,' -o stats.exr

# Issue 24: an adaptive render that runs out of sample indices (a large --sample-offset: a pixel may
# take several times the mean spp) says so: stopped by the sample index limit, not by spp.
"$snell" render "$scenes/refraction.json" --width 32 --height 24 --adaptive --sample-offset 4294967000 --spp 200 \
    --stats=json -o adaptive-limit.exr 2> err.txt; rc=$?
mean=$(tail -1 err.txt | sed -n 's/.*"mean_spp":\([0-9.]*\).*/\1/p')
if awk -v m="${mean:-0}" 'BEGIN { exit !(m >= 200) }'; then
    [ $rc -eq 0 ] && tail -1 err.txt | grep -q '"stopped_by":"spp"' && pass || fail "adaptive near the last index: exit $rc: $(cat err.txt)"
else
    [ $rc -eq 0 ] && tail -1 err.txt | grep -q '"stopped_by":"sample index limit"' && grep -q "stopped by sample index limit" err.txt &&
        grep -q "^snell: warning: the adaptive rounds ran out of sample indices below 2^32 - 1 (--sample-offset 4294967000) at" err.txt &&
        pass || fail "adaptive short of its spp (mean ${mean:-?}): exit $rc: $(cat err.txt)"
fi
echo "adaptive, --sample-offset 4294967000 --spp 200: mean spp ${mean:-?}"

# Issue 24: a cold kernel build prints nothing of the compiler's (PoCL's clang: "N warnings
# generated."); with -q stderr stays empty.
POCL_CACHE_DIR="$work/cold-cache2" "$snell" render ok.json -q -o cold.exr 2> err.txt; rc=$?
[ $rc -eq 0 ] && [ ! -s err.txt ] && pass || fail "a cold build's stderr: exit $rc: $(cat err.txt)"
rm -rf cold-cache2

# Issue 24: the progress line shows no estimate below the spp it is trusted from (16); one shown is
# current, or says the spp it was taken at (never more than the line's own).
"$snell" render ok.json -o progress.exr --width 384 --height 288 --spp 40 --samples-per-launch 1 2> err.txt; rc=$?
bad=$(awk '/^progress:/ { spp = $3; sub("/.*", "", spp); if ($0 ~ /est\./ && spp + 0 < 16) print "below 16: " $0;
    if (match($0, / at [0-9]+ spp/)) { at = substr($0, RSTART + 4) + 0; if (at > spp + 0) print "later: " $0 } }' err.txt)
lines=$(grep -c "^progress:" err.txt)
[ $rc -eq 0 ] && [ -z "$bad" ] && [ "$lines" -ge 3 ] && pass || fail "progress estimates: exit $rc, $lines lines: $bad $(cat err.txt)"

finish
