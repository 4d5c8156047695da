/* test_hostile.c SNELL — hostile scene files against the snell binary (issue 7, "Bad input").
 *
 * Each case writes a scene file and runs `snell render FILE -q -o out.exr` in a child process,
 * killed as a hang after 120 s, measuring its peak RSS (wait4) and wall time; a refusal must come
 * within 20 s. A bad input must exit 1 with one line
 * on stderr, "snell: FILE..." in valid UTF-8, that says what is wrong, within the time and memory
 * bounds, and leave no output file behind; never a crash, a hang, or exit 0 with garbage. Inputs
 * that are valid after all (a BOM, a 30 MB material name, 65536 objects) must render; a file of 10^6
 * objects must load (its last object's error is found).
 *
 * Then a sweep: every value in a scene that uses every key of the format, replaced in turn by
 * each of null, true, "x", [], {}, 1e308 and -1. Every variant must fail with a message naming the
 * file and the replaced value's JSON path (or a path inside it), except the few that are valid
 * (-1 as a coordinate, an empty object list), which must render.
 *
 * Memory bound: a scene file is at most 256 MiB (SN_MAX_SCENE_BYTES) and the JSON parser's memory
 * at most 3 GiB (SN_MAX_PARSE_BYTES), so no input may take snell past RSS_BOUND_MB. */
#define _DEFAULT_SOURCE /* wait4 */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <jansson.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define TIME_LIMIT_S 20.0 /* a refusal (exit 1): it builds no kernel */
/* Killed as a hang past this: a scene that renders spends most of its time building the kernel,
 * which with a cold PoCL cache on 2 loaded cores took past 20 s (issue 24). */
#define HANG_LIMIT_S 120.0
#define RSS_BOUND_MB 4608 /* 256 MiB file + 3 GiB parser budget + allocator overhead + the binary */

static const char *snell;
static int sanitized; /* ASan+UBSan build: its shadow memory and quarantine void the RSS bound */
/* A refusal's bound: the sanitizers' allocator makes parsing a 10^6-object file ~3x slower (29 s of
 * an ASan build on 2 loaded cores, against 9 s released) */
static double time_limit(void) { return sanitized ? 3 * TIME_LIMIT_S : TIME_LIMIT_S; }
static char work[256];
static int failures, cases;

typedef struct {
    int exited, code, sig, timed_out;
    double seconds;
    long rss_kb;
    char err[2048];
} Run;

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void path_in_work(char *out, size_t n, const char *name) { snprintf(out, n, "%s/%s", work, name); }

/* Runs snell render SCENE -q -o WORK/out.exr; stderr goes to WORK/err.txt. */
static Run run_render(const char *scene)
{
    Run r;
    memset(&r, 0, sizeof r);
    char out[512], errpath[512];
    path_in_work(out, sizeof out, "out.exr");
    path_in_work(errpath, sizeof errpath, "err.txt");
    double t0 = now();
    pid_t pid = fork();
    if (pid == 0) {
        int fd = open(errpath, O_WRONLY | O_CREAT | O_TRUNC, 0644), nul = open("/dev/null", O_WRONLY);
        dup2(fd, 2);
        dup2(nul, 1);
        execl(snell, "snell", "render", scene, "-q", "-o", out, (char *)NULL);
        _exit(127);
    }
    int status = 0;
    struct rusage ru;
    memset(&ru, 0, sizeof ru);
    for (;;) {
        pid_t got = wait4(pid, &status, WNOHANG, &ru);
        if (got == pid) break;
        if (got < 0 && errno != EINTR) break;
        if (now() - t0 > HANG_LIMIT_S && !r.timed_out) {
            r.timed_out = 1;
            kill(pid, SIGKILL);
        }
        struct timespec ts = {0, 5 * 1000 * 1000};
        nanosleep(&ts, NULL);
    }
    r.seconds = now() - t0;
    r.rss_kb = ru.ru_maxrss;
    r.exited = WIFEXITED(status);
    r.code = r.exited ? WEXITSTATUS(status) : -1;
    r.sig = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
    FILE *f = fopen(errpath, "rb");
    if (f) {
        size_t n = fread(r.err, 1, sizeof r.err - 1, f);
        r.err[n] = 0;
        fclose(f);
    }
    return r;
}

/* Output files left in the work directory (out.exr, out.exr.tmp.*), removed on the way. */
static int outputs_left(void)
{
    int found = 0;
    DIR *d = opendir(work);
    struct dirent *e;
    while (d && (e = readdir(d))) {
        if (strncmp(e->d_name, "out.exr", 7) != 0) continue;
        char p[600];
        snprintf(p, sizeof p, "%s/%s", work, e->d_name);
        unlink(p);
        ++found;
    }
    if (d) closedir(d);
    return found;
}

/* One line (a single trailing newline), no other control characters, valid UTF-8. */
static int one_line_utf8(const char *s)
{
    size_t n = strlen(s);
    if (n < 2 || s[n - 1] != '\n') return 0;
    for (const unsigned char *p = (const unsigned char *)s; p < (const unsigned char *)s + n - 1;) {
        if (*p < 0x20 || *p == 0x7f) return 0;
        size_t len = *p < 0x80 ? 1 : (*p & 0xe0) == 0xc0 ? 2 : (*p & 0xf0) == 0xe0 ? 3 : (*p & 0xf8) == 0xf0 ? 4 : 0;
        if (!len) return 0;
        for (size_t i = 1; i < len; ++i)
            if ((p[i] & 0xc0) != 0x80) return 0;
        p += len;
    }
    return 1;
}

static void report(const char *label, const Run *r, const char *verdict)
{
    char msg[121];
    snprintf(msg, sizeof msg, "%s", r->err);
    msg[strcspn(msg, "\n")] = 0;
    printf("| %-40s | %4d | %6.2f s | %5ld MB | %s%s\n", label, r->exited ? r->code : -r->sig, r->seconds,
           r->rss_kb / 1024, verdict, msg);
}

#define FAILED(...)                                 \
    do {                                            \
        ++failures;                                 \
        printf("FAIL %s: ", label);                 \
        printf(__VA_ARGS__);                        \
        printf("\n");                               \
    } while (0)

/* Common checks on any run: it ended by itself, in time and memory, with a documented code. */
static int sane(const char *label, const Run *r)
{
    if (r->timed_out) FAILED("killed after %.0f s (a hang)", HANG_LIMIT_S);
    else if (!r->exited) FAILED("killed by signal %d (a crash)", r->sig);
    else if (r->code == 1 && r->seconds > time_limit()) FAILED("a refusal took %.1f s, over %.0f s", r->seconds, time_limit());
    else if (!sanitized && r->rss_kb > RSS_BOUND_MB * 1024L) FAILED("peak RSS %ld MB exceeds %d MB", r->rss_kb / 1024, RSS_BOUND_MB);
    else return 1;
    return 0;
}

/* FILE must fail: exit 1, one line naming FILE and containing want. */
static void expect_bad(const char *label, const char *file, const char *want)
{
    ++cases;
    Run r = run_render(file);
    unlink(file);
    int left = outputs_left();
    report(label, &r, "");
    if (!sane(label, &r)) return;
    char prefix[600];
    snprintf(prefix, sizeof prefix, "snell: %s", file);
    if (r.code != 1) FAILED("exit %d, expected 1", r.code);
    else if (!one_line_utf8(r.err)) FAILED("message is not one line of UTF-8: '%s'", r.err);
    else if (strncmp(r.err, prefix, strlen(prefix)) != 0) FAILED("message does not name the file: '%s'", r.err);
    else if (!strstr(r.err, want)) FAILED("message lacks '%s': '%s'", want, r.err);
    else if (left) FAILED("left %d output files", left);
}

/* FILE is valid: it must render (exit 0) and write the image. */
static void expect_render(const char *label, const char *file)
{
    ++cases;
    Run r = run_render(file);
    char out[512];
    path_in_work(out, sizeof out, "out.exr");
    struct stat st;
    int wrote = stat(out, &st) == 0 && st.st_size > 0;
    int left = outputs_left() - wrote;
    unlink(file);
    report(label, &r, r.code == 0 ? "rendered " : "");
    if (!sane(label, &r)) return;
    if (r.code != 0) FAILED("exit %d, expected a render: '%s'", r.code, r.err);
    else if (!wrote) FAILED("exit 0 without an image");
    else if (left) FAILED("left %d temporary files", left);
}

/* ---- scene text ---- */

static const char *HEAD = "\"camera\": {\"position\": [0, 0, 4], \"look_at\": [0, 0, 0], \"fov\": 40},"
                          " \"image\": {\"width\": 8, \"height\": 6}, \"render\": {\"spp\": 1}";
static const char *SPHERE = "{\"type\":\"sphere\",\"center\":[0,0,0],\"radius\":1,\"material\":\"m\"}";

static FILE *create(char *path, size_t n, const char *name)
{
    path_in_work(path, n, name);
    FILE *f = fopen(path, "wb");
    if (!f) {
        perror(path);
        exit(1);
    }
    return f;
}

static void write_text(char *path, size_t n, const char *name, const char *text)
{
    FILE *f = create(path, n, name);
    fputs(text, f);
    fclose(f);
}

/* A scene of `count` copies of `object`, materials as given. */
static void write_objects(char *path, size_t n, const char *name, const char *materials, const char *object,
                          long count)
{
    FILE *f = create(path, n, name);
    fprintf(f, "{%s, \"materials\": %s, \"objects\": [", HEAD, materials);
    for (long i = 0; i < count; ++i) fprintf(f, "%s%s", i ? "," : "", object);
    fputs("]}", f);
    fclose(f);
}

static void write_long_string(FILE *f, char c, long bytes)
{
    static char chunk[1 << 16];
    memset(chunk, c, sizeof chunk);
    for (long done = 0; done < bytes;) {
        long k = bytes - done < (long)sizeof chunk ? bytes - done : (long)sizeof chunk;
        fwrite(chunk, 1, (size_t)k, f);
        done += k;
    }
}

/* A scene whose material name (name = 1) or material type (name = 0) is a string of `bytes` bytes. */
static void write_big_string(char *path, size_t n, const char *file, long bytes, int as_name)
{
    FILE *f = create(path, n, file);
    fprintf(f, "{%s, \"materials\": {\"", HEAD);
    if (as_name) {
        write_long_string(f, 'n', bytes);
        fputs("\": {\"type\": \"diffuse\", \"color\": [0.5, 0.5, 0.5]}}, \"objects\": [{\"type\":\"sphere\","
              "\"center\":[0,0,0],\"radius\":1,\"material\":\"", f);
        write_long_string(f, 'n', bytes);
        fputs("\"}]}", f);
    } else {
        fputs("m\": {\"type\": \"", f);
        write_long_string(f, 't', bytes);
        fputs("\", \"color\": [0.5, 0.5, 0.5]}}, \"objects\": []}", f);
    }
    fclose(f);
}

static void write_nested(char *path, size_t n, const char *name, int depth, int objects)
{
    FILE *f = create(path, n, name);
    for (int i = 0; i < depth; ++i) fputs(objects ? "{\"a\":" : "[", f);
    fputs("1", f);
    for (int i = 0; i < depth; ++i) fputc(objects ? '}' : ']', f);
    fclose(f);
}

static void hostile_cases(void)
{
    char p[512], text[4096];
    const char *mat = "{\"m\": {\"type\": \"diffuse\", \"color\": [0.5, 0.5, 0.5]}}";

    {
        FILE *f = create(p, sizeof p, "million.json");
        fprintf(f, "{%s, \"materials\": %s, \"objects\": [", HEAD, mat);
        for (long i = 0; i < 999999; ++i) fprintf(f, "%s,", SPHERE);
        fputs("{\"type\":\"sphere\",\"center\":[0,0,0],\"radius\":1,\"material\":\"none\"}]}", f);
        fclose(f);
        expect_bad("10^6 objects (62 MB), the last one wrong", p, "objects[999999].material: unknown material \"none\"");
    }
    write_objects(p, sizeof p, "empties.json", mat, "{}", 16000000);
    expect_bad("16*10^6 empty objects (48 MB)", p, "too large: parsing it needs more than 3072 MiB");
    write_objects(p, sizeof p, "over.json", mat, "0", (1L << 24) + 1);
    expect_bad("2^24 + 1 objects (34 MB)", p, "objects: 16777217 objects exceed snell's limit of 16777216");
    {
        FILE *f = create(p, sizeof p, "max.json");
        fprintf(f, "{%s, \"materials\": {", HEAD);
        for (int i = 0; i < 65536; ++i)
            fprintf(f, "%s\"material-%d\": {\"type\": \"diffuse\", \"color\": [0.5, 0.5, 0.5]}", i ? ", " : "", i);
        fputs("}, \"objects\": [", f);
        for (int i = 0; i < 65536; ++i)
            fprintf(f, "%s{\"type\":\"sphere\",\"center\":[%d,0,-1e6],\"radius\":1,\"material\":\"material-%d\"}",
                    i ? "," : "", i, 65535 - i);
        fputs("]}", f);
        fclose(f);
        expect_render("65536 objects x 65536 materials", p);
    }
    unlink(p);

    snprintf(text, sizeof text, "{%s, \"materials\": {}, \"objects\": []}", HEAD);
    write_text(p, sizeof p, "nothing.json", text);
    expect_render("no objects, no materials (empty buffers)", p);

    write_nested(p, sizeof p, "deep_arrays.json", 100000, 0);
    expect_bad("arrays nested 100000 deep", p, ":1:2049: arrays and objects nested more than 2048 deep");
    write_nested(p, sizeof p, "deep_objects.json", 100000, 1);
    expect_bad("objects nested 100000 deep", p, "nested more than 2048 deep");

    write_big_string(p, sizeof p, "name150.json", 150000000, 1);
    expect_bad("150 MB material name (300 MB file)", p, "bytes exceed snell's limit of 256 MiB for a scene file");
    write_big_string(p, sizeof p, "value300.json", 300000000, 0);
    expect_bad("300 MB string value", p, "bytes exceed snell's limit of 256 MiB for a scene file");
    write_big_string(p, sizeof p, "name30.json", 30000000, 1);
    expect_render("30 MB material name, used (60 MB file)", p);
    write_big_string(p, sizeof p, "value30.json", 30000000, 0);
    expect_bad("30 MB string as material type", p, "materials.m.type: unknown material type a string of 30000000 bytes");
    unlink(p);

    snprintf(text, sizeof text,
             "{\"camera\": {\"position\": [1e308, 1e308, 1e308], \"look_at\": [1e308, 1e308, 1e308], \"up\": [1e308, "
             "1e308, 1e308], \"fov\": 1e308}, \"image\": {\"width\": 1e308, \"height\": 1e308}, \"render\": {\"spp\": "
             "1e308, \"max_depth\": 1e308, \"seed\": 1e308}, \"background\": [1e308, 1e308, 1e308], \"materials\": "
             "{\"m\": {\"type\": \"dielectric\", \"ior\": 1e308, \"color\": [1e308, 1e308, 1e308]}}, \"objects\": "
             "[{\"type\": \"frustum\", \"from\": [1e308, 1e308, 1e308], \"to\": [1e308, 1e308, 1e308], "
             "\"radius_from\": 1e308, \"radius_to\": 1e308, \"material\": \"m\"}]}");
    write_text(p, sizeof p, "e308.json", text);
    expect_bad("1e308 in every numeric field", p, "camera.position[0]: magnitude 1e+308 exceeds snell's limit of 1e+15");
    snprintf(text, sizeof text, "{%s, \"materials\": %s, \"objects\": [{\"type\":\"sphere\",\"center\":[0,0,0],"
             "\"radius\":1e999,\"material\":\"m\"}]}", HEAD, mat);
    write_text(p, sizeof p, "e999.json", text);
    expect_bad("1e999 (overflows a double)", p, "real number overflow");
    snprintf(text, sizeof text, "{%s, \"materials\": %s, \"objects\": [{\"type\":\"sphere\",\"center\":[0,0,0],"
             "\"radius\":123456789012345678901234567890,\"material\":\"m\"}]}", HEAD, mat);
    write_text(p, sizeof p, "bigint.json", text);
    expect_bad("30-digit integer", p, "too big integer");
    snprintf(text, sizeof text, "{%s, \"materials\": {\"g\": {\"type\": \"dielectric\", \"ior\": 1e-300}}, "
             "\"objects\": [{\"type\":\"sphere\",\"center\":[0,0,0],\"radius\":1,\"material\":\"g\"}]}", HEAD);
    write_text(p, sizeof p, "ior.json", text);
    expect_bad("ior 1e-300 (0 in float)", p, "materials.g.ior: 1e-300 is below snell's limit of 1e-15");

    snprintf(text, sizeof text, "{%s, \"materials\": {\"a\": {\"type\": \"diffuse\", \"color\": \"a\"}}, "
             "\"objects\": [{\"type\":\"sphere\",\"center\":[0,0,0],\"radius\":1,\"material\":\"a\"}]}", HEAD);
    write_text(p, sizeof p, "self.json", text);
    expect_bad("material whose color names itself", p, "materials.a.color: must be an array of 3 numbers, got \"a\"");
    snprintf(text, sizeof text, "{%s, \"materials\": {\"a\": \"b\", \"b\": \"a\"}, \"objects\": "
             "[{\"type\":\"sphere\",\"center\":[0,0,0],\"radius\":1,\"material\":\"a\"}]}", HEAD);
    write_text(p, sizeof p, "cycle.json", text);
    expect_bad("materials naming each other", p, "materials.a: must be a material object, got \"b\"");
    snprintf(text, sizeof text, "{%s, \"materials\": {\"a\": {\"type\": \"a\"}}, \"objects\": []}", HEAD);
    write_text(p, sizeof p, "selftype.json", text);
    expect_bad("material whose type is its name", p, "materials.a.type: unknown material type \"a\"");
    snprintf(text, sizeof text, "{%s, \"materials\": {\"m\": {\"type\": \"diffuse\", \"color\": [1, 1, 1]}, "
             "\"m\": {\"type\": \"mirror\"}}, \"objects\": []}", HEAD);
    write_text(p, sizeof p, "dupmat.json", text);
    expect_bad("duplicate material name", p, "duplicate object key");
    snprintf(text, sizeof text, "{%s, \"materials\": %s, \"objects\": [{\"type\":\"sphere\",\"center\":[0,0,0],"
             "\"radius\":1,\"radius\":2,\"material\":\"m\"}]}", HEAD, mat);
    write_text(p, sizeof p, "dupkey.json", text);
    expect_bad("duplicate key in an object", p, "duplicate object key");

    write_text(p, sizeof p, "empty.json", "");
    expect_bad("0-byte file", p, "the file is empty");
    path_in_work(p, sizeof p, "a_directory.json");
    mkdir(p, 0755);
    expect_bad("a directory as the scene", p, "is a directory, not a scene file");
    rmdir(p);
    path_in_work(p, sizeof p, "absent.json");
    expect_bad("a missing file", p, "cannot open: No such file or directory");

    snprintf(text, sizeof text, "\xef\xbb\xbf{%s, \"materials\": %s, \"objects\": [%s]}", HEAD, mat, SPHERE);
    write_text(p, sizeof p, "bom.json", text);
    expect_render("UTF-8 byte order mark", p);
    snprintf(text, sizeof text, "{%s, \"materials\": {\"\xff\xfe\": {\"type\": \"diffuse\", \"color\": [1, 1, 1]}}, "
             "\"objects\": []}", HEAD);
    write_text(p, sizeof p, "badutf8.json", text);
    expect_bad("invalid UTF-8", p, "unable to decode byte 0xff");
    snprintf(text, sizeof text, "{%s, \"materials\": {\"\xed\xa0\x80\": {\"type\": \"mirror\"}}, \"objects\": []}", HEAD);
    write_text(p, sizeof p, "surrogate.json", text);
    expect_bad("UTF-8-encoded surrogate", p, "unable to decode byte 0xed");
    snprintf(text, sizeof text, "{%s, \"materials\": {\"\\ud800\": {\"type\": \"mirror\"}}, \"objects\": []}", HEAD);
    write_text(p, sizeof p, "lone.json", text);
    expect_bad("lone surrogate escape", p, "invalid Unicode");
    snprintf(text, sizeof text, "{%s, \"materials\": {\"a\\u0000b\": {\"type\": \"mirror\"}}, \"objects\": []}", HEAD);
    write_text(p, sizeof p, "nulkey.json", text);
    expect_bad("\\u0000 in a key", p, "NUL byte in object key");
    {
        FILE *f = create(p, sizeof p, "nul.json");
        fprintf(f, "{%s,", HEAD);
        fputc(0, f);
        fputs("\"materials\": {}, \"objects\": []}", f);
        fclose(f);
        expect_bad("a NUL byte in the file", p, "nul.json: a NUL byte at offset 126: not a text file");
    }
    snprintf(text, sizeof text, "{%s, \"materials\": {\"line\\nbreak\\\"quote\": {\"type\": \"metal\"}}, "
             "\"objects\": []}", HEAD);
    write_text(p, sizeof p, "newline.json", text);
    expect_bad("newline and quote in a name", p, "materials.line\\x0abreak\"quote.type: unknown material type \"metal\"");
    snprintf(text, sizeof text, "{%s, \"materials\": %s, \"objects\": [{\"type\":\"sphere\",\"center\":[0,0,0],"
             "\"radius\":1,\"material\":\"a\\nb\\u001b[31m\"}]}", HEAD, mat);
    write_text(p, sizeof p, "escape.json", text);
    expect_bad("control characters in a value", p, "unknown material \"a\\u000ab\\u001b[31m\"");
    /* C1 controls (NEL, CSI) and bidirectional overrides print raw through a terminal: escaped */
    snprintf(text, sizeof text, "{%s, \"materials\": {\"x\\u0085y\\u009b2J\\u202etxt.exe\\u2066\": "
             "{\"type\": \"metal\"}}, \"objects\": []}", HEAD);
    write_text(p, sizeof p, "c1.json", text);
    expect_bad("C1 and bidirectional controls in a name", p,
               "materials.x\\u0085y\\u009b2J\\u202etxt.exe\\u2066.type: unknown material type \"metal\"");
    snprintf(text, sizeof text, "{%s, \"materials\": %s, \"objects\": [{\"type\":\"sphere\",\"center\":[0,0,0],"
             "\"radius\":1,\"material\":\"\\u200f\\u061cz\"}]}", HEAD, mat);
    write_text(p, sizeof p, "bidi.json", text);
    expect_bad("bidirectional marks in a value", p, "unknown material \"\\u200f\\u061cz\"");
    unlink(p);
}

/* ---- the sweep ---- */

static const char *SWEEP_BASE =
    "{\"camera\": {\"position\": [0, 0, 4], \"look_at\": [0, 0, 0], \"up\": [0, 1, 0], \"fov\": 40},"
    " \"image\": {\"width\": 8, \"height\": 6}, \"render\": {\"spp\": 1, \"max_depth\": 4, \"seed\": 3},"
    " \"background\": [0.1, 0.1, 0.1],"
    " \"materials\": {\"d\": {\"type\": \"diffuse\", \"color\": [0.5, 0.5, 0.5], \"emission\": [0, 0, 0]},"
    "   \"mi\": {\"type\": \"mirror\", \"color\": [0.9, 0.9, 0.9]},"
    "   \"g\": {\"type\": \"dielectric\", \"ior\": 1.5, \"color\": [1, 1, 1]},"
    "   \"e\": {\"type\": \"emitter\", \"emission\": [2, 2, 2]}},"
    " \"objects\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1, \"material\": \"d\"},"
    "   {\"type\": \"plane\", \"point\": [0, -1, 0], \"normal\": [0, 1, 0], \"material\": \"mi\"},"
    "   {\"type\": \"cylinder\", \"from\": [2, 0, 0], \"to\": [2, 1, 0], \"radius\": 0.5, \"material\": \"g\"},"
    "   {\"type\": \"frustum\", \"from\": [-2, 0, 0], \"to\": [-2, 1, 0], \"radius_from\": 0.5, \"radius_to\": 0,"
    "    \"material\": \"e\"}]}";

static json_t *sweep_root;
static int sweep_variants, sweep_rendered;

/* Coordinates (any finite number is valid) are the only places where -1 is a valid value. */
static int coordinate_array(const char *path)
{
    static const char *const keys[] = {".position", ".look_at", ".up", ".center", ".point", ".normal", ".from",
                                       ".to", NULL};
    size_t n = strlen(path);
    for (const char *const *k = keys; *k; ++k) {
        size_t kl = strlen(*k);
        if (n >= kl && strcmp(path + n - kl, *k) == 0) return 1;
    }
    return 0;
}

static void sweep_one(const char *path, const char *value_text, int valid, const char *error_path)
{
    char file[512], label[300];
    char *text = json_dumps(sweep_root, JSON_INDENT(1));
    path_in_work(file, sizeof file, "sweep.json");
    FILE *f = fopen(file, "wb");
    fputs(text, f);
    fclose(f);
    free(text);
    snprintf(label, sizeof label, "%s = %s", path, value_text);
    ++sweep_variants;
    Run r = run_render(file);
    int left = outputs_left();
    if (!sane(label, &r)) {
        report(label, &r, "");
        return;
    }
    if (valid) {
        if (r.code != 0 || left != 1) FAILED("valid variant: exit %d, %d files: %s", r.code, left, r.err);
        else ++sweep_rendered;
        return;
    }
    /* the message names the file, then the path (or one inside it) */
    char want[600];
    snprintf(want, sizeof want, "snell: %s: %s", file, error_path);
    size_t wl = strlen(want);
    if (r.code != 1) FAILED("exit %d, expected 1: '%s'", r.code, r.err);
    else if (!one_line_utf8(r.err)) FAILED("message is not one line: '%s'", r.err);
    else if (strncmp(r.err, want, wl) != 0 || !strchr(":.[", r.err[wl]))
        FAILED("message does not start with '%s': '%s'", want, r.err);
    else if (left) FAILED("left %d output files", left);
}

static void sweep(json_t *node, const char *path)
{
    static const char *const names[] = {"null", "true", "\"x\"", "[]", "{}", "1e308", "-1"};
    size_t count = json_is_object(node) ? json_object_size(node) : json_is_array(node) ? json_array_size(node) : 0;
    if (!count) return;
    /* the keys first (iteration must not see the replacements) */
    const char **keys = calloc(count, sizeof *keys);
    size_t k = 0;
    const char *key;
    json_t *v;
    if (json_is_object(node)) json_object_foreach(node, key, v) keys[k++] = key;
    for (size_t i = 0; i < count; ++i) {
        char child[256];
        if (json_is_object(node))
            snprintf(child, sizeof child, "%s%s%s", path, *path ? "." : "", keys[i]);
        else
            snprintf(child, sizeof child, "%s[%zu]", path, i);
        json_t *old = json_is_object(node) ? json_object_get(node, keys[i]) : json_array_get(node, i);
        json_incref(old);
        for (int j = 0; j < 7; ++j) {
            json_t *repl = j == 0 ? json_null() : j == 1 ? json_true() : j == 2 ? json_string("x")
                           : j == 3 ? json_array() : j == 4 ? json_object() : j == 5 ? json_real(1e308) : json_integer(-1);
            int valid = (j == 6 && json_is_array(node) && coordinate_array(path))
                        || (j == 3 && strcmp(child, "objects") == 0);
            /* no materials at all: the first object's reference is what breaks */
            const char *error_path = j == 4 && strcmp(child, "materials") == 0 ? "objects[0].material" : child;
            if (json_is_object(node))
                json_object_set_new(node, keys[i], repl);
            else
                json_array_set_new(node, i, repl);
            sweep_one(child, names[j], valid, error_path);
        }
        if (json_is_object(node))
            json_object_set(node, keys[i], old);
        else
            json_array_set(node, i, old);
        json_decref(old);
        sweep(old, child);
    }
    free(keys);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: test_hostile SNELL [SANITIZED]\n");
        return 2;
    }
    snell = argv[1];
    sanitized = argc > 2 && strcmp(argv[2], "1") == 0;
    snprintf(work, sizeof work, "/tmp/snell-hostile-XXXXXX");
    if (!mkdtemp(work)) {
        perror("mkdtemp");
        return 1;
    }
    printf("| %-40s | exit | time     | peak RSS | message\n", "case");
    hostile_cases();
    json_error_t je;
    sweep_root = json_loads(SWEEP_BASE, 0, &je);
    if (!sweep_root) {
        fprintf(stderr, "sweep base: %s\n", je.text);
        return 1;
    }
    char file[512];
    path_in_work(file, sizeof file, "sweep.json");
    double t0 = now();
    sweep(sweep_root, "");
    json_decref(sweep_root);
    printf("sweep: %d variants of every value (null, true, \"x\", [], {}, 1e308, -1) in %.1f s: %d valid ones rendered, "
           "the rest exit 1 naming the file and the path\n",
           sweep_variants, now() - t0, sweep_rendered);
    unlink(file);
    char errp[512];
    path_in_work(errp, sizeof errp, "err.txt");
    unlink(errp);
    rmdir(work);
    printf("%d hostile cases + %d sweep variants, %d failures\n", cases, sweep_variants, failures);
    return failures != 0;
}
