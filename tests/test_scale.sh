# test_scale.sh SNELL EXR_PROBE TOOLS_DIR — issue 25's loader limits and scene generator, without
# rendering (no acceleration structure is needed): every tools/gen_scene family writes a scene
# that `snell info` loads, with the count it prints, byte for byte the same for the same seed; a
# 10^5-object scene loads in bounded time and memory; the object limit is 2^24, not 65536.
tools=$(realpath "$3")
. "$(dirname "$0")/preamble.sh"

# rss_of CMD...: runs CMD (stdout to out.txt, stderr to err.txt); prints "RC SECONDS PEAK_RSS_MB"
rss_of() {
    python3 - "$@" <<'EOF'
import resource, subprocess, sys, time
t0 = time.monotonic()
with open("out.txt", "w") as o, open("err.txt", "w") as e:
    rc = subprocess.run(sys.argv[1:], stdout=o, stderr=e).returncode
dt = time.monotonic() - t0
print(rc, f"{dt:.2f}", resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss // 1024)
EOF
}

for family in spheres sphereflake lattice tree; do
    for n in 10 1000; do
        if ! python3 "$tools/gen_scene" --family "$family" --count $n --seed 7 -o "$family-$n.json" > gen.txt 2>&1; then
            fail "gen_scene $family $n: $(head -c 600 gen.txt)"
            continue
        fi
        got=$(sed -n 's/.* objects=\([0-9]*\) .*/\1/p' gen.txt)
        # lattice: the box closest to N (within 2% at 10^3); the others exactly N
        tol=$([ "$family" = lattice ] && echo $((n / 50)) || echo 0)
        if [ -z "$got" ] || [ $((got > n ? got - n : n - got)) -gt "$tol" ]; then
            fail "gen_scene $family $n: $got objects, not within $tol of $n: $(cat gen.txt)"
        else pass; fi
        check "snell info $family $n" 0 "^objects: $got (" "$snell" info "$family-$n.json"
        check "a lamp in $family $n" 0 "features:.* emitter.* nee" "$snell" info "$family-$n.json"
    done
    python3 "$tools/gen_scene" --family "$family" --count 1000 --seed 7 -o again.json > /dev/null 2>&1
    if cmp -s again.json "$family-1000.json"; then pass; else fail "gen_scene $family: not deterministic"; fi
    [ "$family" = lattice ] && continue # regular: its seed changes nothing
    python3 "$tools/gen_scene" --family "$family" --count 1000 --seed 8 -o other.json > /dev/null 2>&1
    if cmp -s other.json "$family-1000.json"; then fail "gen_scene $family: --seed changes nothing"; else pass; fi
done
check "gen_scene --help" 0 "sphereflake" python3 "$tools/gen_scene" --help
check "gen_scene: an unknown family" 2 "invalid choice" python3 "$tools/gen_scene" --family cubes --count 10 -o x.json

# 10^5 objects: measured 0.6 s and 160 MB (Release); generous bounds for sanitizer and busy machines
python3 "$tools/gen_scene" --family tree --count 100000 -o tree-1e5.json > /dev/null
read -r rc secs mb < <(rss_of "$snell" info tree-1e5.json)
echo "snell info, 10^5 objects: exit $rc, $secs s, $mb MB"
if [ "$rc" -eq 0 ] && grep -q "^objects: 100000 (" out.txt; then pass; else fail "10^5 objects: exit $rc: $(head -c 600 err.txt)"; fi
if awk -v s="$secs" -v m="$mb" 'BEGIN { exit !(s < 60 && m < 1024) }'; then pass; else fail "10^5 objects: $secs s, $mb MB"; fi

# 65537 objects, refused before issue 25, load now (each object on its own line: the error of the
# last names its line in JSON terms, objects[65536])
python3 "$tools/gen_scene" --family spheres --count 65537 -o many.json > /dev/null
python3 -c 'import sys; t = open(sys.argv[1]).read(); i = t.rindex("\"lamp\""); open(sys.argv[1], "w").write(t[:i] + "\"nowhere\"" + t[i + 6:])' many.json
check "65537 objects load" 1 "many.json: objects\[65536\].material: unknown material \"nowhere\"" "$snell" info many.json
finish
