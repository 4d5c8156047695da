/* scene.c — load and validate a scene file (scene-format-v1) with jansson.
 * Every rule of the contract is checked here, before any OpenCL work starts, and every error
 * names the file and either line:column (syntax) or the JSON path of the offending value. */
#include "scene.h"

#include <errno.h>
#include <fcntl.h>
#include <jansson.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "util.h"

const char *const sn_scene_material_names[SN_SCENE_MAT_TYPES] = {"diffuse", "mirror", "dielectric",
                                                                 "emitter"};
const char *const sn_scene_object_names[SN_SCENE_OBJ_TYPES] = {"sphere", "plane", "cylinder",
                                                               "frustum"};

typedef struct {
    const char *file;
    char *err;
    size_t errlen;
} Ctx;

/* Length of the valid UTF-8 sequence at p (1..4), or 0 if it is not one (overlong forms,
 * surrogates and code points past U+10FFFF are invalid). */
static size_t utf8_seq(const unsigned char *p)
{
    if (p[0] < 0x80) return 1;
    size_t n = p[0] >= 0xc2 && p[0] <= 0xdf ? 2 : p[0] >= 0xe0 && p[0] <= 0xef ? 3 : p[0] >= 0xf0 && p[0] <= 0xf4 ? 4 : 0;
    for (size_t i = 1; i < n; ++i)
        if ((p[i] & 0xc0) != 0x80) return 0;
    if ((p[0] == 0xe0 && p[1] < 0xa0) || (p[0] == 0xed && p[1] > 0x9f) || (p[0] == 0xf0 && p[1] < 0x90)
        || (p[0] == 0xf4 && p[1] > 0x8f))
        return 0;
    return n;
}

/* Whether the UTF-8 sequence at p (len bytes) is a C1 control (U+0080..U+009F) or a bidirectional
 * control (U+061C, U+200E, U+200F, U+202A..U+202E, U+2066..U+2069): printed raw, they move or
 * reorder what a terminal shows. Sets *cp to the code point. */
static int invisible_control(const unsigned char *p, size_t len, unsigned *cp)
{
    if (len == 2) *cp = (unsigned)(p[0] & 0x1f) << 6 | (p[1] & 0x3f);
    else if (len == 3) *cp = (unsigned)(p[0] & 0x0f) << 12 | (unsigned)(p[1] & 0x3f) << 6 | (p[2] & 0x3f);
    else return 0;
    unsigned c = *cp;
    return (c >= 0x80 && c <= 0x9f) || c == 0x61c || c == 0x200e || c == 0x200f || (c >= 0x202a && c <= 0x202e)
           || (c >= 0x2066 && c <= 0x2069);
}

/* Copies text into out as one line of valid UTF-8: control characters and bytes that are not
 * UTF-8 become \xNN, C1 and bidirectional controls \uNNNN, and truncation never splits a
 * character. Scene text reaches messages through keys, names and the parser's "near '...'"
 * excerpts. */
static void one_line(char *out, size_t n, const char *text)
{
    size_t o = 0;
    if (!n) return;
    for (const unsigned char *p = (const unsigned char *)text; *p;) {
        size_t len = utf8_seq(p);
        char esc[8];
        unsigned cp;
        const char *piece = (const char *)p;
        if (len == 0 || *p < 0x20 || *p == 0x7f) {
            snprintf(esc, sizeof esc, "\\x%02x", *p);
            piece = esc;
            len = 4;
            ++p;
        } else if (invisible_control(p, len, &cp)) {
            snprintf(esc, sizeof esc, "\\u%04x", cp);
            piece = esc;
            p += len;
            len = 6;
        } else {
            p += len;
        }
        if (o + len >= n) break;
        memcpy(out + o, piece, len);
        o += len;
    }
    out[o] = 0;
}

/* Formats "FILE: PATH: message" into the context's error buffer; always returns -1. */
static int fail(const Ctx *c, const char *path, const char *fmt, ...)
{
    char msg[512], line[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (path && *path)
        snprintf(line, sizeof line, "%s: %s: %s", c->file, path, msg);
    else
        snprintf(line, sizeof line, "%s: %s", c->file, msg);
    one_line(c->err, c->errlen, line);
    return -1;
}

static const char *type_name(const json_t *v)
{
    switch (json_typeof(v)) {
    case JSON_OBJECT: return "an object";
    case JSON_ARRAY: return "an array";
    case JSON_STRING: return "a string";
    case JSON_INTEGER:
    case JSON_REAL: return "a number";
    case JSON_TRUE:
    case JSON_FALSE: return "a boolean";
    default: return "null";
    }
}

/* A short rendering of a value for messages: numbers in their shortest exact form, short strings quoted with JSON's
 * escapes (so a value with a newline or a quote in it still reads as one line). */
static void describe(const json_t *v, char *out, size_t n)
{
    if (json_is_integer(v)) {
        snprintf(out, n, "%lld", (long long)json_integer_value(v));
        return;
    }
    if (json_is_real(v)) { /* a real stays recognisable as one: 100.0, not 100 */
        sn_fmt_real(out, n, json_real_value(v));
        if (!strpbrk(out, ".eEin")) strncat(out, ".0", n - strlen(out) - 1);
        return;
    }
    if (json_is_string(v) && json_string_length(v) <= 40) {
        const unsigned char *p = (const unsigned char *)json_string_value(v);
        size_t o = 0;
        out[o++] = '"';
        for (; *p && o + 8 < n; ++p) {
            if (*p == '"' || *p == '\\') {
                out[o++] = '\\';
                out[o++] = (char)*p;
            } else if (*p < 0x20 || *p == 0x7f) {
                o += (size_t)snprintf(out + o, n - o, "\\u%04x", *p);
            } else {
                out[o++] = (char)*p;
            }
        }
        if (!*p) {
            out[o++] = '"';
            out[o] = 0;
            return;
        }
    }
    if (json_is_string(v))
        snprintf(out, n, "a string of %zu bytes", json_string_length(v));
    else
        snprintf(out, n, "%s", type_name(v));
}

static void join(char *out, size_t n, const char *base, const char *key)
{
    if (base && *base)
        snprintf(out, n, "%s.%s", base, key);
    else
        snprintf(out, n, "%s", key);
}

/* Rejects keys of obj not in the NULL-terminated list (unknown keys are typos). */
static int check_keys(const Ctx *c, const char *path, json_t *obj, const char *const *allowed)
{
    const char *key;
    json_t *v;
    json_object_foreach(obj, key, v) {
        int ok = 0;
        for (const char *const *a = allowed; *a; ++a)
            if (strcmp(*a, key) == 0) ok = 1;
        if (!ok) {
            char p[256], list[256] = "";
            join(p, sizeof p, path, key);
            for (const char *const *a = allowed; *a; ++a) {
                strncat(list, *a, sizeof list - strlen(list) - 1);
                if (a[1]) strncat(list, ", ", sizeof list - strlen(list) - 1);
            }
            return fail(c, p, "unknown key (expected one of: %s)", list);
        }
    }
    return 0;
}

enum { ANY, POSITIVE, NONNEGATIVE };

static int get_number(const Ctx *c, const char *path, json_t *obj, const char *key, int required,
                      double def, int rule, double *out)
{
    char p[256], got[64];
    join(p, sizeof p, path, key);
    json_t *v = json_object_get(obj, key);
    if (!v) {
        if (required) return fail(c, p, "missing (a number is required)");
        *out = def;
        return 0;
    }
    /* the value is described only for a message: formatting every number of a 10^6-object scene
       took more time than parsing it */
    const char *what = rule == POSITIVE ? "a finite number > 0"
                       : rule == NONNEGATIVE ? "a finite number >= 0" : "a finite number";
    double x = json_is_number(v) ? json_number_value(v) : NAN;
    if (!json_is_number(v) || !isfinite(x) || (rule == POSITIVE && !(x > 0)) || (rule == NONNEGATIVE && !(x >= 0))) {
        describe(v, got, sizeof got);
        return fail(c, p, "must be %s, got %s", what, got);
    }
    if (fabs(x) > SN_MAX_MAGNITUDE) {
        describe(v, got, sizeof got);
        return fail(c, p, "magnitude %s exceeds snell's limit of %g", got, SN_MAX_MAGNITUDE);
    }
    *out = x;
    return 0;
}

static int get_integer(const Ctx *c, const char *path, json_t *obj, const char *key, int required,
                       double def, double lo, double hi, double *out)
{
    char p[256], got[64];
    join(p, sizeof p, path, key);
    json_t *v = json_object_get(obj, key);
    if (!v) {
        if (required) return fail(c, p, "missing (an integer is required)");
        *out = def;
        return 0;
    }
    describe(v, got, sizeof got);
    /* any JSON number with an integral value (64, 64.0, 6.4e1), as on the command line */
    double x = json_is_number(v) ? json_number_value(v) : NAN;
    if (!(x >= lo && x <= hi) || x != floor(x))
        return fail(c, p, "must be an integer in %.0f..%.0f, got %s", lo, hi, got);
    *out = x;
    return 0;
}

static int get_vec3(const Ctx *c, const char *path, json_t *obj, const char *key, int required,
                    const double def[3], int rule, double out[3])
{
    char p[256], got[64];
    join(p, sizeof p, path, key);
    json_t *v = json_object_get(obj, key);
    if (!v) {
        if (required) return fail(c, p, "missing (an array of 3 numbers is required)");
        memcpy(out, def, 3 * sizeof(double));
        return 0;
    }
    if (!json_is_array(v) || json_array_size(v) != 3) {
        if (json_is_array(v))
            return fail(c, p, "must be an array of 3 numbers, got %zu elements", json_array_size(v));
        describe(v, got, sizeof got);
        return fail(c, p, "must be an array of 3 numbers, got %s", got);
    }
    for (int i = 0; i < 3; ++i) {
        json_t *e = json_array_get(v, (size_t)i);
        const char *what = rule == NONNEGATIVE ? "a finite number >= 0" : "a finite number";
        double x = json_is_number(e) ? json_number_value(e) : NAN;
        int bad = !json_is_number(e) || !isfinite(x) || (rule == NONNEGATIVE && !(x >= 0));
        if (bad || fabs(x) > SN_MAX_MAGNITUDE) { /* the path and the value are formatted only for a message */
            char pi[272];
            snprintf(pi, sizeof pi, "%s[%d]", p, i);
            describe(e, got, sizeof got);
            if (bad) return fail(c, pi, "must be %s, got %s", what, got);
            return fail(c, pi, "magnitude %s exceeds snell's limit of %g", got, SN_MAX_MAGNITUDE);
        }
        out[i] = x;
    }
    return 0;
}

static json_t *get_object(const Ctx *c, const char *path, json_t *obj, const char *key, int required,
                          int *status)
{
    char p[256], got[64];
    join(p, sizeof p, path, key);
    json_t *v = json_object_get(obj, key);
    *status = 0;
    if (!v) {
        if (required) *status = fail(c, p, "missing (an object is required)");
        return NULL;
    }
    if (!json_is_object(v)) {
        describe(v, got, sizeof got);
        *status = fail(c, p, "must be an object, got %s", got);
        return NULL;
    }
    return v;
}

static double norm3(const double v[3]) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

int sn_scene_check_camera(const SnScene *s, char *err, size_t errlen)
{
    double d[3], f[3], up[3], cr[3];
    for (int i = 0; i < 3; ++i) d[i] = s->look_at[i] - s->position[i];
    sn_vec3_unsubnormal(d, f); /* tiny but valid vectors: their squares must not underflow to 0 */
    sn_vec3_unsubnormal(s->up, up);
    double fl = norm3(f), ul = norm3(up);
    if (!(fl > 0)) {
        snprintf(err, errlen, "camera.look_at: must differ from camera.position");
        return -1;
    }
    if (!(ul > 0)) {
        snprintf(err, errlen, "camera.up: must be a non-zero vector");
        return -1;
    }
    cr[0] = f[1] * up[2] - f[2] * up[1];
    cr[1] = f[2] * up[0] - f[0] * up[2];
    cr[2] = f[0] * up[1] - f[1] * up[0];
    if (!(norm3(cr) > 1e-9 * fl * ul)) {
        snprintf(err, errlen, "camera.up: must not be parallel to look_at - position");
        return -1;
    }
    return 0;
}

static int load_camera(const Ctx *c, json_t *root, SnScene *s)
{
    static const char *const keys[] = {"position", "look_at", "up", "fov", NULL};
    static const double y_up[3] = {0, 1, 0};
    int st;
    json_t *cam = get_object(c, "", root, "camera", 1, &st);
    if (st) return st;
    if (check_keys(c, "camera", cam, keys) || get_vec3(c, "camera", cam, "position", 1, NULL, ANY, s->position)
        || get_vec3(c, "camera", cam, "look_at", 1, NULL, ANY, s->look_at)
        || get_vec3(c, "camera", cam, "up", 0, y_up, ANY, s->up)
        || get_number(c, "camera", cam, "fov", 1, 0, POSITIVE, &s->fov))
        return -1;
    if (!(s->fov > 0 && s->fov < 180)) {
        char got[32];
        sn_fmt_real(got, sizeof got, s->fov);
        return fail(c, "camera.fov", "must be a number of degrees with 0 < fov < 180, got %s", got);
    }
    char msg[256];
    if (sn_scene_check_camera(s, msg, sizeof msg)) return fail(c, NULL, "%s", msg);
    return 0;
}

const char *const sn_sampler_names[2] = {"independent", "sobol"};

static int load_image_render(const Ctx *c, json_t *root, SnScene *s)
{
    static const char *const ikeys[] = {"width", "height", NULL};
    static const char *const rkeys[] = {"spp", "max_depth", "seed", "sampler", NULL};
    static const double black[3] = {0, 0, 0};
    int st;
    double w, h, spp, depth, seed;
    json_t *img = get_object(c, "", root, "image", 1, &st);
    if (st) return st;
    if (check_keys(c, "image", img, ikeys)
        || get_integer(c, "image", img, "width", 1, 0, 1, SN_MAX_IMAGE_SIDE, &w)
        || get_integer(c, "image", img, "height", 1, 0, 1, SN_MAX_IMAGE_SIDE, &h))
        return -1;
    json_t *r = get_object(c, "", root, "render", 1, &st);
    if (st) return st;
    if (check_keys(c, "render", r, rkeys) || get_integer(c, "render", r, "spp", 1, 0, 1, SN_MAX_SPP, &spp)
        || get_integer(c, "render", r, "max_depth", 0, 16, 1, SN_MAX_DEPTH, &depth)
        || get_integer(c, "render", r, "seed", 0, 0, 0, (double)UINT32_MAX, &seed))
        return -1;
    s->width = (int)w;
    s->height = (int)h;
    s->spp = (uint64_t)spp;
    s->max_depth = (int)depth;
    s->seed = (uint32_t)seed;
    s->sampler = SN_SAMPLER_SOBOL; /* the default by measurement (issue 27: docs/validation.md) */
    json_t *sm = json_object_get(r, "sampler");
    if (sm) {
        s->sampler = -1;
        for (int i = 0; i < 2; ++i)
            if (json_is_string(sm) && strcmp(json_string_value(sm), sn_sampler_names[i]) == 0) s->sampler = i;
        if (s->sampler < 0) {
            char got[64];
            describe(sm, got, sizeof got);
            return fail(c, "render.sampler", "expected \"independent\" or \"sobol\", got %s", got);
        }
    }
    return get_vec3(c, "", root, "background", 0, black, NONNEGATIVE, s->background);
}

static int load_material(const Ctx *c, const char *path, json_t *m, SnSceneMaterial *out)
{
    static const char *const kd[] = {"type", "color", "emission", NULL};
    static const char *const km[] = {"type", "color", NULL};
    static const char *const kt[] = {"type", "ior", "color", NULL};
    static const char *const ke[] = {"type", "emission", NULL};
    static const char *const *const keys[SN_SCENE_MAT_TYPES] = {kd, km, kt, ke};
    static const double zero[3] = {0, 0, 0}, one[3] = {1, 1, 1};
    char p[256], got[64];
    if (!json_is_object(m)) {
        describe(m, got, sizeof got);
        return fail(c, path, "must be a material object, got %s", got);
    }
    json_t *t = json_object_get(m, "type");
    join(p, sizeof p, path, "type");
    if (!t) return fail(c, p, "missing (one of \"diffuse\", \"mirror\", \"dielectric\", \"emitter\")");
    describe(t, got, sizeof got);
    out->type = -1;
    for (int i = 0; i < SN_SCENE_MAT_TYPES; ++i)
        if (json_is_string(t) && strcmp(json_string_value(t), sn_scene_material_names[i]) == 0) out->type = i;
    if (out->type < 0)
        return fail(c, p, "unknown material type %s (expected \"diffuse\", \"mirror\", \"dielectric\" or \"emitter\")", got);
    if (check_keys(c, path, m, keys[out->type])) return -1;
    memcpy(out->color, zero, sizeof out->color);
    memcpy(out->emission, zero, sizeof out->emission);
    out->ior = 1;
    switch (out->type) {
    case SN_SCENE_DIFFUSE:
        return get_vec3(c, path, m, "color", 1, NULL, NONNEGATIVE, out->color)
               || get_vec3(c, path, m, "emission", 0, zero, NONNEGATIVE, out->emission) ? -1 : 0;
    case SN_SCENE_MIRROR: return get_vec3(c, path, m, "color", 0, one, NONNEGATIVE, out->color);
    case SN_SCENE_DIELECTRIC:
        if (get_number(c, path, m, "ior", 1, 0, POSITIVE, &out->ior)) return -1;
        if (out->ior < 1 / SN_MAX_MAGNITUDE) { /* the kernel divides by it, in float */
            char got[32];
            join(p, sizeof p, path, "ior");
            sn_fmt_real(got, sizeof got, out->ior);
            return fail(c, p, "%s is below snell's limit of %g (1/ior must not exceed %g)", got,
                        1 / SN_MAX_MAGNITUDE, SN_MAX_MAGNITUDE);
        }
        return get_vec3(c, path, m, "color", 0, one, NONNEGATIVE, out->color);
    default: return get_vec3(c, path, m, "emission", 1, NULL, NONNEGATIVE, out->emission);
    }
}

static int load_materials(const Ctx *c, json_t *root, SnScene *s)
{
    int st;
    json_t *mats = get_object(c, "", root, "materials", 1, &st);
    if (st) return st;
    size_t n = json_object_size(mats);
    if (n > SN_MAX_MATERIALS)
        return fail(c, "materials", "%zu materials exceed snell's limit of %d", n, SN_MAX_MATERIALS);
    s->materials = calloc(n ? n : 1, sizeof *s->materials);
    if (!s->materials) return fail(c, "materials", "out of memory");
    const char *name;
    json_t *m;
    json_object_foreach(mats, name, m) {
        char p[256];
        snprintf(p, sizeof p, "materials.%.200s", name);
        SnSceneMaterial *out = &s->materials[s->n_materials];
        out->name = strdup(name);
        if (!out->name) return fail(c, p, "out of memory");
        ++s->n_materials;
        if (load_material(c, p, m, out)) return -1;
    }
    return 0;
}

static int coincide_in_float(const double a[3], const double b[3])
{
    for (int i = 0; i < 3; ++i)
        if ((float)a[i] != (float)b[i]) return 0;
    return 1;
}

/* Materials sorted by name, so that resolving 65536 objects against 65536 materials is not 2^32
 * string comparisons. */
static int by_name_order(const void *a, const void *b)
{
    return strcmp((*(const SnSceneMaterial *const *)a)->name, (*(const SnSceneMaterial *const *)b)->name);
}

static int by_name_key(const void *key, const void *elem)
{
    return strcmp(*(const char *const *)key, (*(const SnSceneMaterial *const *)elem)->name);
}

static int load_object(const Ctx *c, const char *path, json_t *o, const SnScene *s,
                       const SnSceneMaterial *const *by_name, SnSceneObject *out)
{
    static const char *const ks[] = {"type", "center", "radius", "material", NULL};
    static const char *const kp[] = {"type", "point", "normal", "material", NULL};
    static const char *const kc[] = {"type", "from", "to", "radius", "material", NULL};
    static const char *const kf[] = {"type", "from", "to", "radius_from", "radius_to", "material", NULL};
    static const char *const *const keys[SN_SCENE_OBJ_TYPES] = {ks, kp, kc, kf};
    char p[256], got[64];
    if (!json_is_object(o)) {
        describe(o, got, sizeof got);
        return fail(c, path, "must be an object, got %s", got);
    }
    json_t *t = json_object_get(o, "type");
    join(p, sizeof p, path, "type");
    if (!t) return fail(c, p, "missing (one of \"sphere\", \"plane\", \"cylinder\", \"frustum\")");
    describe(t, got, sizeof got);
    out->type = -1;
    for (int i = 0; i < SN_SCENE_OBJ_TYPES; ++i)
        if (json_is_string(t) && strcmp(json_string_value(t), sn_scene_object_names[i]) == 0) out->type = i;
    if (out->type < 0)
        return fail(c, p, "unknown object type %s (expected \"sphere\", \"plane\", \"cylinder\" or \"frustum\")", got);
    if (check_keys(c, path, o, keys[out->type])) return -1;

    json_t *mv = json_object_get(o, "material");
    join(p, sizeof p, path, "material");
    if (!mv) return fail(c, p, "missing (the name of a material)");
    if (!json_is_string(mv)) {
        describe(mv, got, sizeof got);
        return fail(c, p, "must be a material name (a string), got %s", got);
    }
    const char *want = json_string_value(mv);
    const SnSceneMaterial *const *hit = bsearch(&want, by_name, (size_t)s->n_materials, sizeof *by_name, by_name_key);
    out->material = hit ? (int)(*hit - s->materials) : -1;
    if (out->material < 0) {
        describe(mv, got, sizeof got);
        return fail(c, p, "unknown material %s (not defined in \"materials\")", got);
    }

    switch (out->type) {
    case SN_SCENE_SPHERE:
        if (get_vec3(c, path, o, "center", 1, NULL, ANY, out->a)
            || get_number(c, path, o, "radius", 1, 0, POSITIVE, &out->r0))
            return -1;
        out->r1 = out->r0;
        return 0;
    case SN_SCENE_PLANE:
        if (get_vec3(c, path, o, "point", 1, NULL, ANY, out->a)
            || get_vec3(c, path, o, "normal", 1, NULL, ANY, out->b))
            return -1;
        join(p, sizeof p, path, "normal");
        double nb[3];
        sn_vec3_unsubnormal(out->b, nb);
        if (!(norm3(nb) > 0)) return fail(c, p, "must be a non-zero vector");
        return 0;
    case SN_SCENE_CYLINDER:
        if (get_vec3(c, path, o, "from", 1, NULL, ANY, out->a) || get_vec3(c, path, o, "to", 1, NULL, ANY, out->b)
            || get_number(c, path, o, "radius", 1, 0, POSITIVE, &out->r0))
            return -1;
        out->r1 = out->r0;
        break;
    default:
        if (get_vec3(c, path, o, "from", 1, NULL, ANY, out->a) || get_vec3(c, path, o, "to", 1, NULL, ANY, out->b)
            || get_number(c, path, o, "radius_from", 1, 0, NONNEGATIVE, &out->r0)
            || get_number(c, path, o, "radius_to", 1, 0, NONNEGATIVE, &out->r1))
            return -1;
        if (!(out->r0 > 0 || out->r1 > 0))
            return fail(c, path, "radius_from and radius_to must not both be 0");
        break;
    }
    join(p, sizeof p, path, "to");
    if (coincide_in_float(out->a, out->b))
        return fail(c, p, "must differ from \"from\" (the axis has zero length at float precision)");
    double len = 0;
    for (int j = 0; j < 3; ++j) len += (out->b[j] - out->a[j]) * (out->b[j] - out->a[j]);
    len = sqrt(len);
    /* The kernel's frustum slope (radius_to - radius_from) / length and its square, in float. */
    if (fabs(out->r1 - out->r0) > SN_MAX_MAGNITUDE * len)
        return fail(c, path, "too flat: |radius_to - radius_from| / axis length is %.3g, more than snell's limit of %g",
                    fabs(out->r1 - out->r0) / len, SN_MAX_MAGNITUDE);
    return 0;
}

static int load_objects(const Ctx *c, json_t *root, SnScene *s)
{
    char got[64];
    json_t *objs = json_object_get(root, "objects");
    if (!objs) return fail(c, "objects", "missing (an array of objects is required)");
    if (!json_is_array(objs)) {
        describe(objs, got, sizeof got);
        return fail(c, "objects", "must be an array, got %s", got);
    }
    size_t n = json_array_size(objs);
    if (n > SN_MAX_OBJECTS)
        return fail(c, "objects", "%zu objects exceed snell's limit of %d", n, SN_MAX_OBJECTS);
    s->objects = calloc(n ? n : 1, sizeof *s->objects);
    const SnSceneMaterial **by_name = malloc((s->n_materials ? (size_t)s->n_materials : 1) * sizeof *by_name);
    if (!s->objects || !by_name) {
        free(by_name);
        return fail(c, "objects", "out of memory");
    }
    for (int i = 0; i < s->n_materials; ++i) by_name[i] = &s->materials[i];
    qsort(by_name, (size_t)s->n_materials, sizeof *by_name, by_name_order);
    int rc = 0;
    for (size_t i = 0; i < n && !rc; ++i) {
        char p[64];
        snprintf(p, sizeof p, "objects[%zu]", i);
        rc = load_object(c, p, json_array_get(objs, i), s, by_name, &s->objects[i]);
        if (!rc) s->n_objects = (int)i + 1;
    }
    free(by_name);
    return rc;
}

/* The scene's identity (SnScene.hash): FNV-1a over what the image is made of, as loaded: the
 * camera, the background and the objects in order, each with its material's properties (not its
 * name: unused materials and names change nothing). The image and render blocks are left out:
 * the command line overrides them, and the headers record size, depth, seed and integrator
 * themselves, as the render used them. */
static void fnv1a(uint64_t *h, const void *data, size_t size)
{
    const unsigned char *b = data;
    for (size_t i = 0; i < size; ++i) *h = (*h ^ b[i]) * 1099511628211ull;
}

static uint64_t content_hash(const SnScene *s)
{
    uint64_t h = 1469598103934665603ull;
    fnv1a(&h, s->position, sizeof s->position);
    fnv1a(&h, s->look_at, sizeof s->look_at);
    fnv1a(&h, s->up, sizeof s->up);
    fnv1a(&h, &s->fov, sizeof s->fov);
    fnv1a(&h, s->background, sizeof s->background);
    for (int i = 0; i < s->n_objects; ++i) {
        const SnSceneObject *o = &s->objects[i];
        const SnSceneMaterial *m = &s->materials[o->material];
        int32_t types[2] = {o->type, m->type};
        fnv1a(&h, types, sizeof types);
        fnv1a(&h, o->a, sizeof o->a);
        fnv1a(&h, o->b, sizeof o->b);
        fnv1a(&h, &o->r0, sizeof o->r0);
        fnv1a(&h, &o->r1, sizeof o->r1);
        fnv1a(&h, m->color, sizeof m->color);
        fnv1a(&h, m->emission, sizeof m->emission);
        fnv1a(&h, &m->ior, sizeof m->ior);
    }
    return h;
}

/* jansson's allocations while a scene is parsed and checked are counted against a budget, so that
 * no input can make the loader's memory grow without bound: the whole file is parsed before its
 * length can be checked, at up to ~100 bytes of parser memory per byte of input (an object of a
 * scene takes 1250-1600 bytes of it, docs/scene-format.md#limits). Swapped in for one load at a time (the
 * host is single-threaded; every value allocated in the window is freed in it). */
typedef union {
    size_t size;
    max_align_t align;
} BudgetHead;

static size_t budget_used;
static int budget_exceeded;

static void *budget_malloc(size_t n)
{
    size_t need = n + sizeof(BudgetHead);
    if (n > SN_MAX_PARSE_BYTES || need > SN_MAX_PARSE_BYTES - budget_used) {
        budget_exceeded = 1;
        return NULL;
    }
    BudgetHead *h = malloc(need);
    if (!h) return NULL;
    h->size = need;
    budget_used += need;
    return h + 1;
}

static void budget_free(void *p)
{
    if (!p) return;
    BudgetHead *h = (BudgetHead *)p - 1;
    budget_used -= h->size;
    free(h);
}

static int load_root(const Ctx *c, json_t *root, SnScene *s)
{
    static const char *const keys[] = {"camera", "image", "render", "background", "materials", "objects", NULL};
    if (!json_is_object(root)) {
        char got[64];
        describe(root, got, sizeof got);
        return fail(c, NULL, "the top level must be an object, got %s", got);
    }
    if (check_keys(c, "", root, keys) || load_camera(c, root, s) || load_image_render(c, root, s)
        || load_materials(c, root, s) || load_objects(c, root, s))
        return -1;
    s->hash = content_hash(s);
    return 0;
}

int sn_scene_load_buffer(const char *name, const char *text, size_t len, SnScene *s, char *err, size_t errlen)
{
    Ctx c = {name, err, errlen};
    memset(s, 0, sizeof *s);
    if (len > SN_MAX_SCENE_BYTES)
        return fail(&c, NULL, "%zu bytes exceed snell's limit of %d MiB for a scene file", len,
                    (int)(SN_MAX_SCENE_BYTES >> 20));
    /* RFC 8259 lets parsers ignore a byte order mark; editors on some systems write one. */
    if (len >= 3 && memcmp(text, "\xef\xbb\xbf", 3) == 0) {
        text += 3;
        len -= 3;
    }
    if (len == 0) return fail(&c, NULL, "the file is empty (a scene is a JSON object)");
    const char *nul = memchr(text, 0, len); /* the parser would take it for the end of the input */
    if (nul) return fail(&c, NULL, "a NUL byte at offset %zu: not a text file", (size_t)(nul - text));
    json_malloc_t old_malloc;
    json_free_t old_free;
    json_get_alloc_funcs(&old_malloc, &old_free);
    json_set_alloc_funcs(budget_malloc, budget_free);
    budget_used = 0;
    budget_exceeded = 0;
    json_error_t je;
    json_t *root = json_loadb(text, len, JSON_REJECT_DUPLICATES, &je);
    int rc = -1;
    if (!root) {
        char line[1024];
        if (budget_exceeded)
            snprintf(line, sizeof line,
                     "%s: too large: parsing it needs more than %d MiB of memory, snell's limit (enough for about "
                     "%d million objects)",
                     name, (int)(SN_MAX_PARSE_BYTES >> 20), SN_MAX_JSON_MOBJECTS);
        else if (json_error_code(&je) == json_error_stack_overflow)
            snprintf(line, sizeof line, "%s:%d:%d: arrays and objects nested more than %d deep (the parser's limit)",
                     name, je.line, je.column, JSON_PARSER_MAX_DEPTH);
        else if (je.line <= 0)
            snprintf(line, sizeof line, "%s: %s", name, *je.text ? je.text : "cannot parse (out of memory)");
        else
            snprintf(line, sizeof line, "%s:%d:%d: %s", name, je.line, je.column, je.text);
        one_line(err, errlen, line);
    } else {
        rc = load_root(&c, root, s);
        json_decref(root);
    }
    json_set_alloc_funcs(old_malloc, old_free);
    if (rc) sn_scene_free(s);
    return rc;
}

int sn_scene_load(const char *path, SnScene *s, char *err, size_t errlen)
{
    Ctx c = {path, err, errlen};
    memset(s, 0, sizeof *s);
    /* O_NONBLOCK: opening a FIFO would otherwise wait for a writer, forever */
    int fd = open(path, O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd < 0) return fail(&c, NULL, "cannot open: %s", strerror(errno));
    struct stat st;
    if (fstat(fd, &st)) {
        int e = errno;
        close(fd);
        return fail(&c, NULL, "cannot read: %s", strerror(e));
    }
    if (!S_ISREG(st.st_mode)) {
        close(fd);
        if (S_ISDIR(st.st_mode)) return fail(&c, NULL, "is a directory, not a scene file");
        return fail(&c, NULL, "is %s, not a regular file (a scene is read from a file, not a pipe or a device)",
                    sn_file_kind(st.st_mode));
    }
    size_t limit = SN_MAX_SCENE_BYTES;
    if ((uintmax_t)st.st_size > limit) {
        close(fd);
        return fail(&c, NULL, "%jd bytes exceed snell's limit of %d MiB for a scene file", (intmax_t)st.st_size,
                    (int)(limit >> 20));
    }
    /* Read at most one byte past the limit: a file growing while it is read has no size to check first. */
    size_t cap = (size_t)st.st_size + 1, n = 0;
    char *buf = malloc(cap);
    int e = 0;
    while (buf && !e) {
        if (n == cap) {
            if (cap > limit) break; /* limit + 1 bytes read */
            size_t grow = cap > limit / 2 ? limit + 1 : 2 * cap;
            char *grown = realloc(buf, grow);
            if (!grown) {
                free(buf);
                buf = NULL;
                break;
            }
            buf = grown;
            cap = grow;
        }
        ssize_t got = read(fd, buf + n, cap - n);
        if (got < 0 && errno != EINTR) e = errno;
        if (got == 0) break;
        if (got > 0) n += (size_t)got;
    }
    close(fd);
    if (!buf) return fail(&c, NULL, "out of memory reading the file");
    if (e || n > limit) {
        free(buf);
        if (e) return fail(&c, NULL, "cannot read: %s", strerror(e));
        return fail(&c, NULL, "more than %d MiB, snell's limit for a scene file", (int)(limit >> 20));
    }
    int rc = sn_scene_load_buffer(path, buf, n, s, err, errlen);
    free(buf);
    return rc;
}

void sn_scene_free(SnScene *s)
{
    for (int i = 0; i < s->n_materials; ++i) free(s->materials[i].name);
    free(s->materials);
    free(s->objects);
    s->materials = NULL;
    s->objects = NULL;
    s->n_materials = s->n_objects = 0;
}
