# preamble.sh — the start every test script shares, sourced as `. "$(dirname "$0")/preamble.sh"`
# by a script whose first two arguments are the snell binary and tests' exr_probe. It leaves the
# script in a fresh working directory $work (removed at exit, after the script's own cleanup()),
# with $snell and $probe as absolute paths, the pass/fail tally and the helpers below; the script
# ends with finish.
set -u
snell=$(realpath "$1") probe=$(realpath "$2")
work=$(mktemp -d "/tmp/snell-$(basename "$0" .sh | sed 's/^test_//')-XXXXXX")
cleanup() { :; }
trap 'cleanup; rm -rf "$work"' EXIT
cd "$work" || exit 1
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
