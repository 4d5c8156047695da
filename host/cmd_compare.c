/* cmd_compare.c — `snell compare A.exr B.exr`: the error of image A against reference B, per
 * channel and overall, as a table or JSON, with an optional false-colour difference PNG and a
 * threshold for CI. The numbers come from metrics.h. */
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "image.h"
#include "metrics.h"
#include "session.h"
#include "util.h"

static const char *const k_metrics[] = {"rmse", "mae", "relmse", "max_abs", NULL};

static void compare_usage(FILE *f)
{
    fprintf(f,
            "usage: snell compare A.exr B.exr [options]\n"
            "\n"
            "Measures how far image A is from the reference B, per channel (R, G, B) and over all\n"
            "three: RMSE, MAE, relMSE = mean((a-b)^2 / (b^2 + 0.01^2)) (snell's definition, not\n"
            "pbrt-v4's MRSE, which divides by (b + 0.01)^2), the largest absolute difference and the\n"
            "pixel where it is, PSNR (peak 1.0) and the count of pixels with a non-finite (NaN or\n"
            "infinite) value in each image. A value is compared only where it is finite in both\n"
            "images; the others are left out of the means.\n"
            "\n"
            "options:\n"
            "      --json          print one JSON object instead of the table; the overall values\n"
            "                      are the keys rmse, mae, relmse, max_abs, max_x, max_y, psnr,\n"
            "                      nonfinite_a, nonfinite_b (null where not finite: psnr of identical\n"
            "                      images, or means when nothing could be compared), per channel under\n"
            "                      \"channels\"\n"
            "      --diff PATH     write a false-colour PNG of |A-B| (mean over channels, viridis,\n"
            "                      scaled to the 99th percentile; magenta: non-finite in either image)\n"
            "      --threshold X   exit 1 when the chosen metric (overall) is above X, cannot be\n"
            "                      computed, or A has non-finite pixels (for CI)\n"
            "      --metric M      the metric --threshold tests: rmse (default), mae, relmse, max_abs\n"
            "  -h, --help          this help\n"
            "\n"
            "Images must have the same size (and R, G, B channels); otherwise a one-line error and exit 1.\n"
            "exit status: 0 ok (and within the threshold), 1 bad input or threshold exceeded, 2 usage\n");
}

static double metric_value(const SnChannelMetrics *m, int which)
{
    switch (which) {
    case 0: return m->rmse;
    case 1: return m->mae;
    case 2: return m->relmse;
    default: return m->max_abs;
    }
}

static json_t *json_number_or_null(double v)
{
    return isfinite(v) ? json_real(v) : json_null();
}

static json_t *channel_json(const SnChannelMetrics *m)
{
    json_t *o = json_object();
    json_object_set_new(o, "rmse", json_number_or_null(m->rmse));
    json_object_set_new(o, "mae", json_number_or_null(m->mae));
    json_object_set_new(o, "relmse", json_number_or_null(m->relmse));
    json_object_set_new(o, "max_abs", json_number_or_null(m->max_abs));
    json_object_set_new(o, "max_x", json_integer(m->max_x));
    json_object_set_new(o, "max_y", json_integer(m->max_y));
    json_object_set_new(o, "psnr", json_number_or_null(m->psnr));
    json_object_set_new(o, "nonfinite_a", json_integer(m->nonfinite_a));
    json_object_set_new(o, "nonfinite_b", json_integer(m->nonfinite_b));
    return o;
}

static void fmt(char *buf, size_t n, double v, const char *spec)
{
    if (isnan(v))
        snprintf(buf, n, "-");
    else if (isinf(v))
        snprintf(buf, n, "%s", v > 0 ? "inf" : "-inf");
    else
        snprintf(buf, n, spec, v);
}

static void describe(const char *label, const char *path, const SnImage *img, const SnImageMeta *m, FILE *f)
{
    fprintf(f, "%s: %s  %dx%d", label, path, img->width, img->height);
    if (m->has_snell)
        fprintf(f, ", %llu spp, %s, seed %u", (unsigned long long)m->spp, m->precision[0] ? m->precision : "?",
                m->seed);
    fputc('\n', f);
}

static void print_table(const SnMetrics *mt, FILE *f)
{
    static const char *const names[4] = {"R", "G", "B", "overall"};
    fprintf(f, "%-8s %12s %12s %12s %12s %11s %9s %12s %12s\n", "channel", "rmse", "mae", "relmse", "max_abs",
            "at x,y", "psnr dB", "nonfinite A", "nonfinite B");
    for (int c = 0; c < 4; ++c) {
        const SnChannelMetrics *m = c < 3 ? &mt->ch[c] : &mt->overall;
        char rmse[32], mae[32], rel[32], mx[32], at[32], psnr[32];
        fmt(rmse, sizeof rmse, m->rmse, "%.6g");
        fmt(mae, sizeof mae, m->mae, "%.6g");
        fmt(rel, sizeof rel, m->relmse, "%.6g");
        fmt(mx, sizeof mx, m->max_abs, "%.6g");
        fmt(psnr, sizeof psnr, m->psnr, "%.2f");
        if (m->max_x >= 0)
            snprintf(at, sizeof at, "%d,%d", m->max_x, m->max_y);
        else
            snprintf(at, sizeof at, "-");
        fprintf(f, "%-8s %12s %12s %12s %12s %11s %9s %12ld %12ld\n", names[c], rmse, mae, rel, mx, at, psnr,
                m->nonfinite_a, m->nonfinite_b);
    }
}

/* The threshold check in words, with the reason it fails: the metric above the threshold, the
 * metric not computable, or non-finite pixels in A (which fail it whatever the metric says). */
static void threshold_verdict(const char *metric, double value, double threshold, long nonfinite_a, char *out,
                              size_t n)
{
    char v[32], t[32], bad[96] = "";
    fmt(v, sizeof v, value, "%.6g");
    sn_fmt_real(t, sizeof t, threshold);
    if (nonfinite_a > 0)
        snprintf(bad, sizeof bad, "%ld non-finite pixel%s in A", nonfinite_a, nonfinite_a == 1 ? "" : "s");
    if (value != value)
        snprintf(out, n, "%s cannot be computed (no value is finite in both images)%s%s: the check fails", metric,
                 bad[0] ? ", and " : "", bad);
    else if (!(value <= threshold))
        snprintf(out, n, "%s %s exceeds the threshold %s%s%s", metric, v, t, bad[0] ? ", and " : "", bad);
    else if (bad[0])
        snprintf(out, n, "%s: the check fails (%s %s is within the threshold %s)", bad, metric, v, t);
    else
        snprintf(out, n, "%s %s <= %s", metric, v, t);
}

/* compare's own options (of the table's, only --help) */
enum { O_JSON, O_DIFF, O_THRESHOLD, O_METRIC, O_COUNT };
static const SnOwnOption k_own[O_COUNT] = {[O_JSON] = {"json", 0}, [O_DIFF] = {"diff", 1},
                                           [O_THRESHOLD] = {"threshold", 1},
                                           [O_METRIC] = {"metric", 1}};

typedef struct {
    int as_json, metric, metric_set, have_threshold;
    double threshold;
    const char *diff;
} CompareArgs;

static int own_option(void *user, int which, const char *value)
{
    CompareArgs *c = user;
    switch (which) {
    case O_JSON: c->as_json = 1; break;
    case O_DIFF:
        if (sn_opt_path("compare", "--diff", value)) return -1;
        c->diff = value;
        break;
    case O_THRESHOLD:
        if (sn_opt_number("compare", "threshold", value, 0, INFINITY, 0, &c->threshold)) return -1;
        c->have_threshold = 1;
        break;
    case O_METRIC:
        c->metric_set = 1;
        for (c->metric = 0; k_metrics[c->metric] && strcmp(k_metrics[c->metric], value); ++c->metric) {}
        if (!k_metrics[c->metric]) {
            fprintf(stderr, "snell compare: --metric: expected rmse, mae, relmse or max_abs, got '%s'\n", value);
            return -1;
        }
        break;
    }
    return 0;
}

int sn_cmd_compare(int argc, char **argv)
{
    sn_catch_signals_fatal(); /* a signal ends it at once, leaving no temporary file */
    CompareArgs c = {0, 0, 0, 0, 0, NULL};
    SnRenderArgs ra;
    int first = 0;
    if (sn_parse_command_line(argc, argv, "compare", SN_CMD_COMPARE, k_own, O_COUNT, own_option, &c, &ra, &first))
        return SN_EXIT_USAGE;
    if (ra.help) {
        compare_usage(stdout);
        return SN_EXIT_OK;
    }
    if (first != argc - 2) {
        fprintf(stderr, "snell compare: expected two images, A.exr and the reference B.exr (see snell compare --help)\n");
        return SN_EXIT_USAGE;
    }
    int as_json = c.as_json, metric = c.metric, metric_set = c.metric_set, have_threshold = c.have_threshold;
    double threshold = c.threshold;
    const char *diff = c.diff;
    const char *pa = argv[first], *pb = argv[first + 1];
    char err[8400];
    const SnNamedPath in[] = {{"image A", pa}, {"the reference B", pb}}, out[] = {{"--diff", diff}};
    if (sn_check_distinct_files(in, 2, out, 1, err, sizeof err)) {
        fprintf(stderr, "snell compare: %s\n", err);
        return SN_EXIT_USAGE;
    }
    if (diff && sn_check_image_ext("compare", "--diff", diff, "png", "a PNG image")) return SN_EXIT_USAGE;
    if (metric_set && !have_threshold)
        fprintf(stderr, "snell compare: warning: --metric has no effect without --threshold (the table and JSON "
                        "show every metric)\n");
    SnImage a, b;
    SnImageMeta ma, mb;
    if (sn_exr_read(pa, &a, &ma, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        return SN_EXIT_INPUT;
    }
    if (sn_exr_read(pb, &b, &mb, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        sn_image_free(&a);
        return SN_EXIT_INPUT;
    }
    SnMetrics mt;
    int status = SN_EXIT_OK;
    if (sn_metrics_compute(&a, &b, &mt, err, sizeof err)) {
        fprintf(stderr, "snell: %s vs %s: %s\n", pa, pb, err);
        status = SN_EXIT_INPUT;
        goto done;
    }
    if (diff && sn_metrics_diff_png(&a, &b, diff, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        status = SN_EXIT_INPUT;
        goto done;
    }
    double value = metric_value(&mt.overall, metric);
    int exceeded = have_threshold && (!(value <= threshold) || mt.overall.nonfinite_a > 0);
    if (as_json) {
        json_t *o = json_object();
        json_object_set_new(o, "a", json_string(pa));
        json_object_set_new(o, "b", json_string(pb));
        json_object_set_new(o, "width", json_integer(a.width));
        json_object_set_new(o, "height", json_integer(a.height));
        json_object_set_new(o, "pixels_compared", json_integer(mt.pixels_compared));
        json_t *overall = channel_json(&mt.overall);
        json_object_update(o, overall);
        json_decref(overall);
        json_t *chs = json_object();
        json_object_set_new(chs, "R", channel_json(&mt.ch[0]));
        json_object_set_new(chs, "G", channel_json(&mt.ch[1]));
        json_object_set_new(chs, "B", channel_json(&mt.ch[2]));
        json_object_set_new(o, "channels", chs);
        if (have_threshold) {
            json_object_set_new(o, "metric", json_string(k_metrics[metric]));
            json_object_set_new(o, "threshold", json_real(threshold));
            json_object_set_new(o, "exceeded", json_boolean(exceeded));
        }
        char *text = json_dumps(o, JSON_INDENT(2) | JSON_PRESERVE_ORDER);
        json_decref(o);
        if (!text) {
            fprintf(stderr, "snell: out of memory\n");
            status = SN_EXIT_SYSTEM;
            goto done;
        }
        printf("%s\n", text);
        free(text);
    } else {
        describe("A", pa, &a, &ma, stdout);
        describe("B", pb, &b, &mb, stdout);
        printf("%ld of %ld pixels compared (finite in both)\n\n", mt.pixels_compared, (long)a.width * a.height);
        print_table(&mt, stdout);
        if (diff) printf("\ndifference image: %s\n", diff);
        if (have_threshold) {
            char verdict[256];
            threshold_verdict(k_metrics[metric], value, threshold, mt.overall.nonfinite_a, verdict, sizeof verdict);
            printf("%sthreshold: %s\n", diff ? "" : "\n", verdict);
        }
    }
    if (exceeded) {
        char verdict[256];
        threshold_verdict(k_metrics[metric], value, threshold, mt.overall.nonfinite_a, verdict, sizeof verdict);
        fprintf(stderr, "snell: %s: %s\n", pa, verdict);
        status = SN_EXIT_INPUT;
    }
done:
    sn_image_free(&a);
    sn_image_free(&b);
    fflush(stdout);
    return status;
}
