#!/usr/bin/env bash
# test_layering.sh HOST_DIR LIBRARY — the host modules (X.c with its X.h) form no cycle, by the
# headers they include and by the functions they call (the library's undefined symbols against
# its defined ones, nm), and no command file (cmd_*.c, cmd_util.c being the commands' shared
# helpers) includes another's header or calls another's functions: what commands share lives in
# a module below them (session.c, cmd_util.c), and main.c only dispatches.
set -u
host=$1 lib=$2
fails=0 passes=0
fail() { echo "FAIL: $*"; fails=$((fails + 1)); }
pass() { passes=$((passes + 1)); }
command_file() { case $1 in cmd_util) return 1 ;; cmd_*) return 0 ;; *) return 1 ;; esac; }

# "FROM TO" edges between modules, by #include "..."
includes=$(for f in "$host"/*.[ch] "$host"/*/*.[ch]; do
    m=$(basename "$f"); m=${m%.[ch]}
    sed -n 's/^#include "\(.*\)\.h".*/\1/p' "$f" | while read -r h; do
        h=$(basename "$h"); [ "$h" != "$m" ] && echo "$m $h"
    done
done | sort -u)
# "FROM TO" edges by calls: a symbol one object uses (U) that another defines
calls=$(nm -A "$lib" 2> /dev/null | awk '
    { obj = $1; sub(/^.*:/, "", obj); sub(/:.*$/, "", obj); n = split($1, p, ":"); obj = p[n - 1]
      sub(/\.c\.o$/, "", obj); sub(/\.o$/, "", obj) }
    $(NF - 1) == "U" { used[obj, $NF] = 1; next }
    $(NF - 1) ~ /^[TDBR]$/ { def[$NF] = obj }
    END { for (k in used) { split(k, q, SUBSEP); if ((q[2] in def) && def[q[2]] != q[1]) print q[1], def[q[2]] } }' |
    sort -u)
[ -n "$calls" ] && pass || fail "no call edges read from $lib (nm)"

for kind in includes calls; do
    edges=${!kind}
    if loop=$(printf '%s\n' "$edges" | tsort 2>&1 >/dev/null) && [ -z "$loop" ]; then pass
    else fail "the $kind of host/ form a cycle: $(echo "$loop" | tr '\n' ' ')"; fi
    while read -r from to; do
        [ -n "$from" ] || continue
        if command_file "$from" && command_file "$to"; then fail "$from uses $to ($kind)"; fi
    done <<< "$edges"
done
# main.c dispatches: it includes the commands, the launcher (for MPI) and util.h, nothing else
extra=$(printf '%s\n' "$includes" | awk '$1 == "main" && $2 != "commands" && $2 != "launcher" && $2 != "util"')
[ -z "$extra" ] && pass || fail "main.c includes more than dispatch needs: $extra"

echo "$passes passed, $fails failed"
[ $fails -eq 0 ]
