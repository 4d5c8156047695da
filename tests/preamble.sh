# preamble.sh — the start every test script shares, sourced as `. "$(dirname "$0")/preamble.sh"`
# by a script whose first two arguments are the snell binary and tests' exr_probe. It leaves the
# script in a fresh working directory $work (removed at exit, after the script's own cleanup()),
# with $snell and $probe as absolute paths, the pass/fail tally and the helpers below; the script
# ends with finish.
set -u
snell=$(realpath "$1") probe=$(realpath "$2")
work=$(mktemp -d "/tmp/snell-$(basename "$0" .sh | sed 's/^test_//')-XXXXXX")
cleanup() { :; }
# Every process a test starts in the background goes through spawn, and whatever of them still
# runs when the script exits (a failure, a timeout's signal) is killed with its children.
spawned=()
reap() {
    local p
    for p in "${spawned[@]}"; do
        kill -0 "$p" 2> /dev/null || continue
        pkill -KILL -P "$p" 2> /dev/null
        kill -KILL "$p" 2> /dev/null
    done
}
trap 'reap; cleanup; rm -rf "$work"' EXIT
trap 'exit 129' HUP
trap 'exit 130' INT
trap 'exit 143' TERM
cd "$work" || exit 1
# SN_TEST_SAMPLER=S runs a script's `snell render`s with --sampler S (its references, by `snell
# reference`, stay independent): the estimate, target, adaptive and merge tests under each sampler
# by name, whatever the default (sobol, issue 27)
if [ -n "${SN_TEST_SAMPLER:-}" ]; then
    real_snell=$snell snell=$work/snell-sampler
    printf '#!/bin/sh\nif [ "$1" = render ]; then shift; exec "%s" render --sampler "%s" "$@"; fi\nexec "%s" "$@"\n' \
        "$real_snell" "$SN_TEST_SAMPLER" "$real_snell" > "$snell"
    chmod +x "$snell"
fi
fails=0 passes=0
fail() { echo "FAIL: $*"; fails=$((fails + 1)); }
pass() { passes=$((passes + 1)); }
# finish: the tally, and the exit status (0: nothing failed)
finish() {
    echo "$passes passed, $fails failed"
    [ "$fails" -eq 0 ]
}
# check NAME WANT_RC GREP_PATTERN COMMAND... : exit status and a pattern in stdout+stderr
check() {
    local name=$1 want=$2 pat=$3
    shift 3
    "$@" > out.txt 2> err.txt
    local rc=$?
    if [ $rc -ne "$want" ]; then fail "$name: exit $rc, expected $want: $(head -c 600 err.txt)"; return; fi
    if [ -n "$pat" ] && ! grep -q -- "$pat" out.txt err.txt; then fail "$name: no '$pat' in: $(head -c 600 err.txt out.txt)"; return; fi
    pass
}
# field FILE KEY: a value exr_probe prints for an image (spp, seed, est_relmse, ...)
field() { "$probe" "$1" 2> /dev/null | sed -n "s/.*\b$2=\([^ ]*\).*/\1/p"; }
# metric A B KEY: a figure of `snell compare A B --json` (max_abs, relmse, ...)
metric() { "$snell" compare "$1" "$2" --json | sed -n "s/^  \"$3\": \(.*\),$/\1/p"; }
# within A B LIMIT: max |A - B| <= LIMIT; prints the figure
within() {
    local d; d=$(metric "$1" "$2" max_abs)
    echo "max |$1 - $2| = ${d:-?}"
    if awk -v d="${d:-1}" -v l="$3" 'BEGIN { exit !(d <= l) }'; then pass; else fail "$1 vs $2: max_abs ${d:-?} > $3"; fi
}
# spawn COMMAND...: runs it in the background ($pid) with the default dispositions of the signals
# a test sends (a background job of a script starts with SIGINT and SIGQUIT ignored, and snell
# keeps a signal ignored at start ignored); redirections go on the spawn line.
spawn() {
    env --default-signal=HUP,INT,QUIT,TERM "$@" &
    pid=$!
    spawned+=("$pid")
}
# wait_stage FILE STAGE PID [SECONDS]: waits until FILE (snell's SNELL_READY_FILE) has the line
# STAGE ("signals", "render", "write PATH"): 0; 1 (and a failure) when PID ends first or SECONDS
# (default 120) pass.
wait_stage() {
    local file=$1 stage=$2 p=$3 limit=${4:-120} n=0
    while ! grep -qxF -- "$stage" "$file" 2> /dev/null; do
        if ! kill -0 "$p" 2> /dev/null; then
            grep -qxF -- "$stage" "$file" 2> /dev/null && return 0
            fail "process $p ended before '$stage' in $file"
            return 1
        fi
        n=$((n + 1))
        if [ $n -gt $((limit * 20)) ]; then
            fail "no '$stage' in $file after $limit s"
            return 1
        fi
        sleep 0.05
    done
}
# reap_one PID [SECONDS]: waits for PID (started by spawn) at most SECONDS (default 120), killing
# it after that; its exit status in $rc (137 when killed).
reap_one() {
    local p=$1 limit=${2:-120} n=0
    while kill -0 "$p" 2> /dev/null && [ $n -lt $((limit * 20)) ]; do
        sleep 0.05
        n=$((n + 1))
    done
    if kill -0 "$p" 2> /dev/null; then
        fail "process $p still running after $limit s: killed"
        pkill -KILL -P "$p" 2> /dev/null
        kill -KILL "$p" 2> /dev/null
    fi
    wait "$p"
    rc=$?
}
