#!/bin/bash
# test_gpu_compile.sh CLANG KERNEL_FILE... — the kernel program compiled as a GPU's OpenCL compiler
# would see it, with no GPU here: clang (the front end of most GPU drivers' OpenCL compilers) for
# three GPU back ends — SPIR 64-bit bitcode, NVIDIA's PTX, AMD's GCN — at one path a work-item
# (SN_LANES=1, what a GPU runs) in float and double, every feature, baked counts with per-pixel
# counts (adaptive sampling), 16 lanes (--lanes 16 on a GPU; to SPIR only, where it takes 0.5 s
# against 14 s to PTX and 56 s to GCN), and the probes' programs, with
# warnings as errors. PoCL alone would let x86-only builtins, its own extensions or a double in a
# float build pass; this proves the source portable OpenCL C 1.2, not that a GPU runs it right
# (docs/design.md). Exit 77 (skipped) where clang or its NVPTX / AMDGPU back ends are missing.
set -u
clang=$1
shift
if ! command -v "$clang" > /dev/null 2>&1; then echo "no clang: skipped"; exit 77; fi
targets=$("$clang" --print-targets 2>/dev/null)
if ! grep -q nvptx64 <<< "$targets" || ! grep -q amdgcn <<< "$targets"; then
    echo "$clang has no NVPTX or AMDGPU back end: skipped"
    exit 77
fi
work=$(mktemp -d /tmp/snell-gpu-compile-XXXXXX)
trap 'rm -rf "$work"' EXIT
cat "$@" > "$work/program.cl" || exit 1

all="-DSN_HAS_SPHERE -DSN_HAS_PLANE -DSN_HAS_CYLINDER -DSN_HAS_FRUSTUM -DSN_HAS_DIFFUSE -DSN_HAS_MIRROR
     -DSN_HAS_DIELECTRIC -DSN_HAS_EMITTER -DSN_HAS_EMISSION -DSN_HAS_BACKGROUND -DSN_HAS_NEE"
baked="-DSN_N_SPHERE=4 -DSN_N_PLANE=2 -DSN_N_CYLINDER=2 -DSN_N_FRUSTUM=2 -DSN_PER_PIXEL_COUNTS"
programs=(
    "-DSN_LANES=1 $all"
    "-DSN_LANES=1 -DSN_DOUBLE $all"
    "-DSN_LANES=1 $all $baked"
    "-DSN_LANES=1 -DSN_PROBE"
    "-DSN_LANES=1 -DSN_PROBE -DSN_HAS_DIELECTRIC -DSN_DOUBLE"
    "-DSN_LANES=1 -DSN_PROBE $all"
    "-DSN_LANES=1 $all -DSN_HAS_BVH"
    "-DSN_LANES=1 -DSN_DOUBLE $all -DSN_HAS_BVH"
    "-DSN_LANES=1 -DSN_PROBE $all -DSN_HAS_BVH"
)
backends=(
    "spir64 -emit-llvm"
    "nvptx64-nvidia-nvcl"
    "amdgcn-amd-amdhsa -mcpu=gfx1030 -nogpulib"
)
fails=0 passes=0
# compile BACKEND PROGRAM: one build, counted; __OPENCL_VERSION__ is the device's, defined by each
# OpenCL implementation, not by clang. -O2, near the drivers' own default (-O3): at -O1 clang 14's
# AMDGPU register allocator gave up on the double BVH program ("ran out of registers"), which -O2
# and -O3 compile, in less time.
compile() {
    # shellcheck disable=SC2086
    if "$clang" -x cl -cl-std=CL1.2 -D__OPENCL_VERSION__=120 -Xclang -finclude-default-header -Wall -Werror \
        -O2 -target $1 $2 -S "$work/program.cl" -o "$work/out" 2> "$work/err"; then
        passes=$((passes + 1))
    else
        echo "FAIL: $1 with $(echo $2): $(head -c 800 "$work/err")"
        fails=$((fails + 1))
    fi
}
for b in "${backends[@]}"; do
    for p in "${programs[@]}"; do compile "$b" "$p"; done
done
compile "spir64 -emit-llvm" "-DSN_LANES=16 $all"
compile "spir64 -emit-llvm" "-DSN_LANES=16 $all -DSN_HAS_BVH"
echo "$passes passed, $fails failed"
[ "$fails" -eq 0 ]
