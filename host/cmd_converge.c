/* cmd_converge.c — `snell converge`: error against run time. Renders progressively and, at
 * logarithmically spaced checkpoints (of rendering time, or of spp), reads the image back and
 * measures it against a reference and states its own estimated error (host/estimate.h; without
 * a reference, the estimate alone); the read-back and metrics are kept off the clock, so the
 * seconds are pure rendering. Writes a CSV, prints a table and the log-log slope of RMSE (ideal
 * -1/2 for Monte Carlo), and plots it with gnuplot. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "display.h"
#include "adaptive.h"
#include "estimate.h"
#include "fit.h"
#include "merge.h"
#include "metrics.h"
#include "session.h"
#include "tempfiles.h"
#include "util.h"

#define MAX_CHECKPOINTS 4096

typedef struct {
    double seconds; /* rendering time so far (launches only) */
    uint64_t spp;
    double rmse, relmse;  /* against the reference (NaN without one) */
    double est_rmse, est_relmse; /* the image's own estimate (NaN below 2 spp) */
    double samples_per_s; /* pixel samples per second of rendering, cumulative */
} Point;

typedef struct {
    int use_double;
    int adaptive; /* --adaptive sampling (per-pixel counts) */
    int sampler;  /* SN_SAMPLER_* */
    const char *name; /* in tables, plots and file names: the precision, uniform/adaptive or the sampler */
    int width, height;
    Point *p;
    size_t n;
    double render_seconds, overhead_seconds, build_seconds;
    uint64_t nonfinite;
    SnLogFit fit;
    int fit_ok;
} Run;

typedef struct {
    SnRenderArgs r;   /* scene overrides, device, precision, quiet */
    const char *reference, *csv, *plot;
    uint64_t spp;     /* spp mode: checkpoints at log-spaced spp up to this */
    double seconds;   /* time mode */
    int per_decade;
    int compare_precision;
    int compare_adaptive; /* uniform, then adaptive sampling, at the same precision */
    int compare_sampler;  /* independent, then sobol samples, at the same precision */
    SnDisplay *display;   /* --display-server (NULL: none) */
} Args;

static void converge_usage(FILE *f)
{
    fprintf(f,
            "usage: snell converge SCENE.json [--reference REF.exr] (--seconds T | --spp N) [options]\n"
            "\n"
            "Renders SCENE.json progressively and, at logarithmically spaced checkpoints, measures the\n"
            "error of the image so far against the reference REF.exr (make one with `snell reference`)\n"
            "and its estimated error (from the variance of each pixel's mean, as `snell render` states\n"
            "it); without --reference the estimate alone, and the fit is of the estimated RMSE.\n"
            "With --seconds the checkpoints are spaced in rendering time and the fit is of RMSE against\n"
            "seconds; with --spp they are spaced in samples per pixel (deterministic for a seed) and the\n"
            "fit is against spp. Seconds count rendering only: reading the image back and computing the\n"
            "metrics at a checkpoint is off the clock (its share is reported).\n"
            "Prints a table (seconds, spp, RMSE, relMSE, Msamples/s) and the least-squares slope of\n"
            "log10(RMSE) against log10(seconds or spp) with its r^2; plain Monte Carlo converges at\n"
            "slope -1/2. If the reference has the render's seed, the render takes the samples after the\n"
            "reference's, so the two stay independent.\n"
            "\n"
            "options:\n"
            "      --reference PATH      the reference EXR (same size as the render; optional)\n"
            "      --seconds T           render for T seconds of rendering time\n"
            "      --spp N               render N samples per pixel\n"
            "      --csv PATH            write the checkpoints as CSV: seconds,spp,rmse,relmse,samples_per_s,\n"
            "                            est_rmse,est_relmse (samples_per_s: pixel samples per second so\n"
            "                            far; rmse, relmse empty without a reference); with\n"
            "                            --compare-precision, PATH-float.csv and PATH-double.csv\n"
            "      --plot PATH           write a log-log PNG of RMSE (left) and relMSE (right) against\n"
            "                            seconds (or spp), true and estimated, with the ideal slopes\n"
            "                            -1/2 and -1 through the first checkpoint\n"
            "                            (needs gnuplot)\n"
            "      --precision P         float (default) or double\n"
            "      --compare-precision   run float, then double, with the same seed: two tables, two\n"
            "                            fits, one plot with both curves\n"
            "      --adaptive            adaptive sampling, as `snell render --adaptive` (spp: the mean)\n"
            "      --compare-adaptive    run uniform, then adaptive sampling, with the same seed: two\n"
            "                            tables, two fits, one plot (CSV: PATH-uniform.csv, PATH-adaptive.csv)\n"
            "      --sampler S           independent or sobol (as `snell render --sampler`)\n"
            "      --compare-sampler     run independent, then sobol samples, with the same seed: two\n"
            "                            tables, two fits, one plot (CSV: PATH-independent.csv, PATH-sobol.csv)\n"
            "      --per-decade K        checkpoints per decade (1..50, default 6)\n"
            "      --width W, --height H image size (1..%d; overrides the scene)\n"
            "      --seed S              random seed (overrides the scene)\n"
            "      --max-depth D         most scattering events per path (overrides the scene)\n"
            "      --device I            OpenCL device index (see `snell devices`; default 0)\n"
            "      --integrator I        path (BSDF sampling only) or nee (next-event estimation with MIS;\n"
            "                            the default wherever the scene has a light to sample)\n"
            "      --no-specialize       build the all-features kernel instead of the scene's own\n"
            "      --lanes N             paths a work-item traces at once (1, 4, 8, 16; default by device)\n"
            "      --kernels DIR         load kernel sources from DIR instead of the built-in copies\n"
            "      --display-server HOST:PORT  stream each run's image as it converges to tev (see render\n"
            "                            --help); its last frame is the run's last checkpoint\n"
            "  -q, --quiet               print only the fit lines\n"
            "  -h, --help                this help\n"
            "\n"
            "Ctrl-C (or SIGTERM, SIGHUP) stops after the pass in flight, takes a last checkpoint, writes\n"
            "what there is and exits 128 + the signal's number; the same signal again stops at once.\n"
            "exit status: 0 ok, 1 bad input, 2 usage, 3 OpenCL or system failure, 130/143/129 stopped by\n"
            "SIGINT/SIGTERM/SIGHUP\n",
            SN_MAX_IMAGE_SIDE);
}

/* converge's own options, beside render's it shares (--spp and --seconds set the checkpoints) */
enum { O_REF, O_CSV, O_PLOT, O_CMP, O_CMP_ADAPTIVE, O_CMP_SAMPLER, O_PER_DECADE, O_COUNT };
static const SnOwnOption k_own[O_COUNT] = {
    [O_REF] = {"reference", 1}, [O_CSV] = {"csv", 1},
    [O_PLOT] = {"plot", 1}, [O_CMP] = {"compare-precision", 0}, [O_CMP_ADAPTIVE] = {"compare-adaptive", 0},
    [O_CMP_SAMPLER] = {"compare-sampler", 0},
    [O_PER_DECADE] = {"per-decade", 1}};

static int own_option(void *user, int which, const char *value)
{
    Args *a = user;
    const char *cmd = "converge";
    double v;
    switch (which) {
    case O_REF:
        if (sn_opt_path(cmd, "--reference", value)) return -1;
        a->reference = value;
        break;
    case O_CSV:
        if (sn_opt_path(cmd, "--csv", value)) return -1;
        a->csv = value;
        break;
    case O_PLOT:
        if (sn_opt_path(cmd, "--plot", value) || sn_check_image_ext(cmd, "--plot", value, "png", "a PNG plot")) return -1;
        a->plot = value;
        break;
    case O_CMP: a->compare_precision = 1; break;
    case O_CMP_ADAPTIVE: a->compare_adaptive = 1; break;
    case O_CMP_SAMPLER: a->compare_sampler = 1; break;
    case O_PER_DECADE:
        if (sn_opt_number(cmd, "per-decade", value, 1, 50, 1, &v)) return -1;
        a->per_decade = (int)v;
        break;
    }
    return 0;
}

/* 0 ok (a->r.help: --help), -1 after a usage message. */
static int parse(int argc, char **argv, Args *a)
{
    memset(a, 0, sizeof *a);
    a->per_decade = 6;
    if (sn_parse_command_line(argc, argv, "converge", SN_CMD_CONVERGE, k_own, O_COUNT, own_option, a, &a->r, NULL))
        return -1;
    if (a->r.help) return 0;
    /* the checkpoints' schedule, not scene overrides: the render loop is driven per checkpoint */
    a->spp = a->r.spp;
    a->seconds = a->r.seconds;
    a->r.spp = 0;
    a->r.seconds = 0;
    if ((a->seconds > 0) == (a->spp > 0)) {
        fprintf(stderr, "snell converge: give one of --seconds T (checkpoints in time) or --spp N (checkpoints in "
                        "spp)\n");
        return -1;
    }
    return 0;
}

/* ---- one run ------------------------------------------------------------------------------ */

/* One error column of the table: "-" where there is none (no reference; an estimate before 2 spp). */
static void print_error(double v)
{
    if (isfinite(v))
        printf(" %12.6g", v);
    else
        printf(" %12s", "-");
}

typedef struct {
    SnRenderer *r;
    SnAdaptive *ad;     /* adaptive sampling's rounds (NULL: uniform) */
    const SnImage *ref; /* NULL: none, the estimate alone */
    SnImage img;
    Run *run;
    double clock; /* rendering seconds so far */
    double per_sample;
    int quiet;
    SnDisplay *display; /* a frame after each pass when due, off the clock */
} Ctx;

static int add_point(Ctx *x, char *err, size_t errlen)
{
    double t0 = sn_now();
    SnMetrics m;
    m.overall.rmse = m.overall.relmse = NAN;
    if (sn_renderer_read(x->r, &x->img, err, errlen) || (x->ref && sn_metrics_compute(&x->img, x->ref, &m, err, errlen)))
        return -1;
    SnEstimate e;
    if (x->r->spp_done < 2 || sn_estimate(&x->img, &e)) e.rmse = e.relmse = NAN;
    Run *run = x->run;
    if (run->n == MAX_CHECKPOINTS) return 0;
    Point *p = &run->p[run->n++];
    p->seconds = x->clock;
    p->spp = sn_renderer_spp(x->r); /* adaptive: the mean */
    p->rmse = m.overall.rmse;
    p->relmse = m.overall.relmse;
    p->est_rmse = e.rmse;
    p->est_relmse = e.relmse;
    p->samples_per_s = x->clock > 0 ? (double)x->r->samples_done / x->clock : 0;
    run->overhead_seconds += sn_now() - t0;
    if (!x->quiet) {
        printf("%10.4f %10llu", p->seconds, (unsigned long long)p->spp);
        print_error(p->rmse);
        print_error(p->relmse);
        print_error(p->est_rmse);
        print_error(p->est_relmse);
        printf(" %11.3f\n", p->samples_per_s / 1e6);
        fflush(stdout);
    }
    return 0;
}

/* One launch of n samples a pixel (adaptive: about n, by its rounds), timed onto the clock. */
static int pass(Ctx *x, uint32_t n, char *err, size_t errlen)
{
    double t0 = sn_now();
    uint64_t before = x->r->samples_done;
    if (x->ad ? sn_adaptive_pass(x->ad, x->r, n, NULL, err, errlen) : sn_renderer_pass(x->r, n, err, errlen)) return -1;
    double dt = sn_now() - t0, traced = (double)(x->r->samples_done - before) / ((double)x->r->width * x->r->height);
    x->clock += dt;
    if (traced > 0) x->per_sample = dt / traced;
    sn_display_pass(x->display, x->r, NULL);
    return 0;
}

static int run_spp(Ctx *x, uint64_t total, int per_decade, char *err, size_t errlen)
{
    uint64_t *steps = malloc(MAX_CHECKPOINTS * sizeof *steps);
    if (!steps) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    size_t n = sn_log_steps_u64(1, total, per_decade, steps, MAX_CHECKPOINTS);
    int rc = 0;
    for (size_t k = 0; k < n && !rc && !sn_interrupted; ++k) {
        while (!rc && sn_renderer_spp(x->r) < steps[k] && !sn_interrupted) {
            /* as `snell render` tunes them (~0.1 s, at most doubling the spp), cut at the checkpoint */
            double want = sn_next_samples(x->r, 0, 0, 0, x->per_sample, 0),
                   left = (double)(steps[k] - sn_renderer_spp(x->r));
            rc = pass(x, (uint32_t)(want < left ? want : left), err, errlen);
        }
        if (!rc) rc = add_point(x, err, errlen);
    }
    free(steps);
    return rc;
}

static int run_time(Ctx *x, double limit, int per_decade, char *err, size_t errlen)
{
    int rc = pass(x, 1, err, errlen);
    if (!rc) rc = add_point(x, err, errlen);
    double *times = malloc(MAX_CHECKPOINTS * sizeof *times);
    if (!times) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    size_t n = rc || x->clock >= limit ? 0 : sn_log_steps(x->clock, limit, per_decade, times, MAX_CHECKPOINTS);
    for (size_t k = 1; k < n && !rc && !sn_interrupted; ++k) {
        if (x->clock >= times[k]) continue; /* a long launch went past this checkpoint */
        while (!rc && x->clock < times[k] && !sn_interrupted) {
            /* land on the checkpoint: no launch longer than the time left to it */
            double want = sn_next_samples(x->r, 0, 0, 0, x->per_sample, 0), left = ceil((times[k] - x->clock) / x->per_sample);
            rc = pass(x, (uint32_t)(want < left ? want : left < 1 ? 1 : left), err, errlen);
        }
        if (!rc) rc = add_point(x, err, errlen);
    }
    free(times);
    return rc;
}

/* Builds a renderer for one precision and sampling and runs the checkpoints; -1 with err. */
static int run_one(SnCl *cl, const SnScene *s, const SnFeatures *features, const Args *a, int use_double,
                   int adaptive, int sampler, uint64_t sample_offset, const SnImage *ref, Run *run, char *err,
                   size_t errlen)
{
    memset(run, 0, sizeof *run);
    run->use_double = use_double;
    run->adaptive = adaptive;
    run->sampler = sampler;
    run->name = a->compare_sampler    ? sn_sampler_names[sampler]
                : a->compare_adaptive ? (adaptive ? "adaptive" : "uniform")
                : adaptive            ? (use_double ? "double, adaptive" : "float, adaptive")
                                      : use_double ? "double" : "float";
    SnFeatures own = *features, *f = &own;
    own.per_pixel_counts = adaptive;
    own.sampler = sampler;
    run->width = s->width;
    run->height = s->height;
    run->p = calloc(MAX_CHECKPOINTS, sizeof *run->p);
    SnRenderer r;
    if (!run->p) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    if (sn_renderer_init(&r, cl, s, f, use_double, a->r.kernels, err, errlen)) {
        sn_signals_reassert();
        return -1;
    }
    run->build_seconds = r.build_seconds;
    r.sample_offset = sample_offset;
    SnAdaptive ad;
    Ctx x = {&r, NULL, ref, {0}, run, 0, 0, a->r.quiet, a->display};
    char label[300];
    snprintf(label, sizeof label, "%s %s", sn_file_name(a->r.scene), run->name);
    sn_display_set_label(a->display, label);
    int rc = sn_image_alloc(&x.img, r.width, r.height) || sn_image_alloc_var(&x.img) ||
             (adaptive && a->display && sn_image_alloc_spp(&x.img)); /* the counts: the display's channel */
    if (rc) snprintf(err, errlen, "out of memory for a %dx%d image", r.width, r.height);
    if (!rc && adaptive) {
        rc = sn_adaptive_init(&ad, &r, a->spp, 0, 1, err, errlen);
        if (!rc) x.ad = &ad;
    }
    /* An empty launch first, off the clock: PoCL finishes compiling the kernel at its first launch. */
    if (!rc) rc = sn_renderer_pass(&r, 0, err, errlen);
    sn_signals_reassert(); /* the compiler's own handlers (build, first launch) out again */
    if (!rc && !a->r.quiet) {
        printf("\n%s%s:\n%10s %10s %12s %12s %12s %12s %11s\n", run->name,
               a->compare_sampler ? " sampler" : a->compare_adaptive || adaptive ? " sampling" : " precision", "seconds",
               "spp", "rmse", "relmse", "est.rmse", "est.relmse", "Msamples/s");
        fflush(stdout);
    }
    if (!rc) sn_announce("render");
    if (!rc) rc = a->spp ? run_spp(&x, a->spp, a->per_decade, err, errlen)
                         : run_time(&x, a->seconds, a->per_decade, err, errlen);
    /* interrupted: one last checkpoint at where the render stopped */
    if (!rc && sn_interrupted && r.spp_done && (run->n == 0 || run->p[run->n - 1].spp != sn_renderer_spp(&r)))
        rc = add_point(&x, err, errlen);
    if (!rc && r.spp_done > 0) /* the run's last frame: its last checkpoint's image */
        sn_display_final(a->display, &x.img, sn_renderer_mean_spp(&r));
    if (x.ad) sn_adaptive_free(x.ad);
    run->render_seconds = x.clock;
    if (sn_renderer_nonfinite(&r, &run->nonfinite, err, errlen)) run->nonfinite = 0;
    sn_image_free(&x.img);
    sn_renderer_free(&r);
    if (rc) return -1;
    double xs[MAX_CHECKPOINTS], ys[MAX_CHECKPOINTS];
    size_t nf = 0; /* without a reference, the estimate's points (from 2 spp on) */
    for (size_t i = 0; i < run->n; ++i) {
        double y = ref ? run->p[i].rmse : run->p[i].est_rmse;
        if (!isfinite(y)) continue;
        xs[nf] = a->spp ? (double)run->p[i].spp : run->p[i].seconds;
        ys[nf++] = y;
    }
    run->fit_ok = sn_fit_loglog(xs, ys, nf, &run->fit) == 0;
    return 0;
}

/* ---- outputs ------------------------------------------------------------------------------- */

/* PATH with -float or -double before its extension (for --compare-precision). */
static void tagged_path(const char *path, const char *tag, char *out, size_t n)
{
    const char *slash = strrchr(path, '/'), *dot = strrchr(path, '.');
    if (dot && (!slash || dot > slash + 1))
        snprintf(out, n, "%.*s-%s%s", (int)(dot - path), path, tag, dot);
    else
        snprintf(out, n, "%s-%s", path, tag);
}

typedef struct {
    const char *path;
    const Run *run;
} CsvOut;

/* The checkpoints as CSV into tmp (sn_atomic_write's fill). */
static int fill_csv(void *user, const char *tmp, char *err, size_t errlen)
{
    const CsvOut *o = user;
    FILE *f = fopen(tmp, "w");
    if (!f) {
        snprintf(err, errlen, "cannot write %s: %s", o->path, strerror(errno));
        return -1;
    }
    fprintf(f, "seconds,spp,rmse,relmse,samples_per_s,est_rmse,est_relmse\n");
    for (size_t i = 0; i < o->run->n; ++i) {
        const Point *p = &o->run->p[i];
        char t[2][32] = {"", ""}, e[2][32] = {"", ""}; /* empty: not known (no reference; under 2 spp) */
        if (isfinite(p->rmse)) snprintf(t[0], sizeof t[0], "%.9g", p->rmse);
        if (isfinite(p->relmse)) snprintf(t[1], sizeof t[1], "%.9g", p->relmse);
        if (isfinite(p->est_rmse)) snprintf(e[0], sizeof e[0], "%.9g", p->est_rmse);
        if (isfinite(p->est_relmse)) snprintf(e[1], sizeof e[1], "%.9g", p->est_relmse);
        fprintf(f, "%.6f,%llu,%s,%s,%.6g,%s,%s\n", p->seconds, (unsigned long long)p->spp, t[0], t[1],
                p->samples_per_s, e[0], e[1]);
    }
    int bad = ferror(f);
    if (fclose(f) || bad) {
        snprintf(err, errlen, "cannot write %s: %s", o->path, strerror(errno));
        return -1;
    }
    return 0;
}

static int write_csv(const char *path, const Run *run, char *err, size_t errlen)
{
    CsvOut o = {path, run};
    return sn_atomic_write(path, "", fill_csv, &o, err, errlen);
}

/* A string as a single-quoted gnuplot literal (quotes doubled). */
static void gp_string(FILE *f, const char *s)
{
    fputc('\'', f);
    for (; *s; ++s) {
        if (*s == '\'') fputc('\'', f);
        if (*s != '\n') fputc(*s, f);
    }
    fputc('\'', f);
}

typedef struct {
    const char *path;
    const Args *a;
    const char *integrator;
    const Run *runs;
    int nruns, have_ref;
} PlotOut;

/* The plot, by gnuplot, into tmp (sn_atomic_write's fill). */
static int fill_plot(void *user, const char *tmp, char *err, size_t errlen)
{
    const PlotOut *o = user;
    const char *path = o->path, *integrator = o->integrator;
    const Args *a = o->a;
    const Run *runs = o->runs;
    int nruns = o->nruns, have_ref = o->have_ref;
    FILE *gp = popen("gnuplot", "w");
    if (!gp) {
        snprintf(err, errlen, "cannot write %s: cannot run gnuplot: %s", path, strerror(errno));
        return -1;
    }
    static const char *const colours[2] = {"#1f77b4", "#d62728"};
    const char *xname = a->spp ? "samples per pixel" : "seconds of rendering";
    fprintf(gp, "set encoding utf8\nset terminal pngcairo size 1500,600 enhanced font 'sans,11'\nset output ");
    gp_string(gp, tmp);
    char title[4300];
    snprintf(title, sizeof title, "%s (%dx%d, %s): error against %s", sn_file_name(a->r.scene),
             runs[0].width, runs[0].height, integrator, a->spp ? "samples" : "time");
    fprintf(gp, "\nset multiplot layout 1,2 title ");
    gp_string(gp, title);
    fprintf(gp, " noenhanced\nset logscale xy\nset format x '10^{%%L}'\nset format y '10^{%%L}'\n"
                "set grid xtics ytics mxtics mytics lc rgb '#dddddd'\nset key top right box opaque\n"
                "set xlabel '%s'\n", xname);
    /* x, true rmse, estimated rmse, true relmse, estimated relmse ('?' where not known: gnuplot
     * skips it) */
    for (int k = 0; k < nruns; ++k) {
        fprintf(gp, "$d%d << EOD\n", k);
        for (size_t i = 0; i < runs[k].n; ++i) {
            const Point *p = &runs[k].p[i];
            double v[4] = {p->rmse, p->est_rmse, p->relmse, p->est_relmse};
            fprintf(gp, "%.9g", a->spp ? (double)p->spp : p->seconds);
            for (int c = 0; c < 4; ++c)
                if (isfinite(v[c])) fprintf(gp, " %.9g", v[c]); else fprintf(gp, " ?");
            fprintf(gp, "\n");
        }
        fprintf(gp, "EOD\n");
    }
    /* left RMSE (Monte Carlo's slope -1/2), right relMSE (slope -1), each with the ideal slope
     * through the first checkpoint of each curve */
    for (int panel = 0; panel < 2; ++panel) {
        int col = panel ? 4 : 2;
        double slope = panel ? -1.0 : -0.5;
        fprintf(gp, "set ylabel '%s%s'\nplot ", panel ? "relMSE" : "RMSE",
                have_ref ? ": against the reference (solid), estimated (dotted)" : ", estimated");
        for (int k = 0; k < nruns; ++k) {
            const Run *run = &runs[k];
            char label[160];
            if (run->fit_ok && !panel)
                snprintf(label, sizeof label, "%s: slope %.3f, r² %.4f", run->name, run->fit.slope, run->fit.r2);
            else
                snprintf(label, sizeof label, "%s", run->name);
            if (have_ref)
                fprintf(gp, "%s$d%d using 1:%d with linespoints lw 2 pt 7 ps 0.7 lc rgb '%s' title '%s' noenhanced",
                        k ? ", " : "", k, col, colours[k], label);
            fprintf(gp, "%s$d%d using 1:%d with linespoints dt 3 lw 2 pt 6 ps 0.7 lc rgb '%s' title '%s%s' noenhanced",
                    have_ref || k ? ", " : "", k, col + 1, colours[k], have_ref ? "estimated, " : "",
                    have_ref ? run->name : label);
            size_t i0 = 0; /* the first checkpoint of the curve */
            while (i0 < run->n && !isfinite(have_ref ? (panel ? run->p[i0].relmse : run->p[i0].rmse)
                                                     : (panel ? run->p[i0].est_relmse : run->p[i0].est_rmse)))
                ++i0;
            char ideal[80];
            snprintf(ideal, sizeof ideal, "ideal slope %s (%s)", panel ? "-1" : "-1/2", run->name);
            if (i0 < run->n) {
                const Point *p = &run->p[i0];
                double x0 = a->spp ? (double)p->spp : p->seconds,
                       y0 = have_ref ? (panel ? p->relmse : p->rmse) : (panel ? p->est_relmse : p->est_rmse);
                if (x0 > 0 && y0 > 0 && isfinite(y0))
                    fprintf(gp, ", %.9g*(x/%.9g)**%g with lines dt 2 lw 1.5 lc rgb '%s' title '%s' noenhanced", y0,
                            x0, slope, colours[k],
                            nruns > 1 ? ideal : panel ? "ideal slope -1 through the first checkpoint"
                                                      : "ideal slope -1/2 through the first checkpoint");
            }
        }
        fprintf(gp, "\n");
    }
    fprintf(gp, "unset multiplot\n");
    fprintf(gp, "\nset output\n");
    int st = pclose(gp);
    if (st != 0) {
        snprintf(err, errlen, "cannot write %s: gnuplot failed (status %d)", path, st);
        return -1;
    }
    return 0;
}

static int write_plot(const char *path, const Args *a, const char *integrator, const Run *runs, int nruns,
                      int have_ref, char *err, size_t errlen)
{
    PlotOut o = {path, a, integrator, runs, nruns, have_ref};
    return sn_atomic_write(path, ".png", fill_plot, &o, err, errlen);
}

static void print_summary(const Args *a, const Run *run, FILE *f)
{
    const char *prec = run->name;
    if (run->fit_ok)
        fprintf(f, "fit (%s): log10 %s = %.4f %+.4f log10 %s, r^2 %.4f over %d checkpoints (ideal slope -0.5)\n", prec,
                a->reference ? "rmse" : "est.rmse", run->fit.intercept, run->fit.slope, a->spp ? "spp" : "seconds",
                run->fit.r2, run->fit.n);
    else
        fprintf(f, "fit (%s): not enough checkpoints to fit a slope (%d)\n", prec, run->fit.n);
}

/* ---- the command -------------------------------------------------------------------------- */

/* A converge: the command line, the settings, the reference and the runs (one, or two to compare).
 * Each step below prints its own message and returns the exit status. */
typedef struct {
    Args a;
    int nruns_asked;           /* 2 with --compare-precision, --compare-adaptive or --compare-sampler, else 1 */
    char csv_paths[2][4200];   /* --csv, tagged per run when there are two ("": none) */
    SnSettings set;            /* the reference must match its identity */
    SnImage ref;               /* --reference (empty: none) */
    SnImageMeta rm;            /* its header */
    uint64_t offset;           /* the first sample index of every run */
    Run runs[2];
    int nruns;                 /* the runs that started */
    char err[8400];
} Converge;

/* The checks of the command line beside the parser's: one comparison at most, and no output that
 * is an input or another output. */
static int check_command_line(Converge *cv)
{
    const Args *a = &cv->a;
    if (a->compare_precision + a->compare_adaptive + a->compare_sampler > 1) {
        fprintf(stderr, "snell converge: give one of --compare-precision, --compare-adaptive and --compare-sampler\n");
        return SN_EXIT_USAGE;
    }
    cv->nruns_asked = a->compare_precision || a->compare_adaptive || a->compare_sampler ? 2 : 1;
    for (int k = 0; k < cv->nruns_asked && a->csv; ++k) {
        if (cv->nruns_asked > 1)
            tagged_path(a->csv, a->compare_sampler    ? sn_sampler_names[k]
                               : a->compare_adaptive ? (k ? "adaptive" : "uniform")
                               : k                  ? "double"
                                                    : "float",
                        cv->csv_paths[k], sizeof cv->csv_paths[k]);
        else
            snprintf(cv->csv_paths[k], sizeof cv->csv_paths[k], "%s", a->csv);
    }
    const SnNamedPath in[] = {{"the scene", a->r.scene}, {"--reference", a->reference}},
                      out[] = {{"--csv", a->csv ? cv->csv_paths[0] : NULL},
                               {"--csv", a->csv && cv->nruns_asked > 1 ? cv->csv_paths[1] : NULL},
                               {"--plot", a->plot}};
    if (sn_check_distinct_files(in, 2, out, 3, cv->err, sizeof cv->err)) {
        fprintf(stderr, "snell converge: %s\n", cv->err);
        return SN_EXIT_USAGE;
    }
    return SN_EXIT_OK;
}

/* Reads --reference: it must show the image this render converges to (its integrator, seed and
 * precision may differ, its scene, size and depth may not). */
static int load_reference(Converge *cv)
{
    const char *path = cv->a.reference;
    const SnScene *s = &cv->set.scene;
    SnImage *ref = &cv->ref;
    if (sn_exr_read(path, ref, &cv->rm, cv->err, sizeof cv->err)) {
        fprintf(stderr, "snell: %s\n", cv->err);
        return SN_EXIT_INPUT;
    }
    if (ref->width != s->width || ref->height != s->height) {
        fprintf(stderr, "snell: %s is %dx%d but the render is %dx%d (pass --width %d --height %d, or make "
                        "a reference at this size)\n", path, ref->width, ref->height, s->width, s->height,
                ref->width, ref->height);
        return SN_EXIT_INPUT;
    }
    char was[128], now[128];
    const char *what = cv->rm.has_snell ? sn_meta_mismatch(ref->width, ref->height, &cv->rm, s->width, s->height,
                                                           &cv->set.id, 1, was, now, sizeof was)
                                        : NULL;
    if (what) {
        fprintf(stderr, "snell: %s shows another image: its %s is %s, this render's is %s\n", path, what, was, now);
        return SN_EXIT_INPUT;
    }
    return SN_EXIT_OK;
}

/* Before the runs: --csv and --plot can be created, and gnuplot is there for --plot. */
static int check_outputs(Converge *cv)
{
    const Args *a = &cv->a;
    for (int k = 0; k < cv->nruns_asked && a->csv; ++k) {
        if (sn_check_writable(cv->csv_paths[k], cv->err, sizeof cv->err)) {
            fprintf(stderr, "snell: %s\n", cv->err);
            return SN_EXIT_INPUT;
        }
    }
    if (a->plot && sn_check_writable(a->plot, cv->err, sizeof cv->err)) {
        fprintf(stderr, "snell: %s\n", cv->err);
        return SN_EXIT_INPUT;
    }
    if (a->plot && !sn_have_program("gnuplot")) {
        fprintf(stderr, "snell: --plot needs gnuplot, which is not on PATH (Debian/Ubuntu: apt-get install "
                        "gnuplot-nox)\n");
        return SN_EXIT_SYSTEM;
    }
    return SN_EXIT_OK;
}

/* The first sample index: with the reference's seed, after its samples, so the two are
 * independent; the runs' samples must stay below 2^32 - 1. */
static int choose_sample_offset(Converge *cv)
{
    const SnImageMeta *rm = &cv->rm;
    cv->offset = 0;
    if (rm->has_snell && rm->seed == cv->set.scene.seed) cv->offset = sn_meta_sample_end(rm);
    if (cv->offset + (cv->a.spp ? cv->a.spp : 0) > SN_LAST_SAMPLE_INDEX) {
        fprintf(stderr, "snell: %s: the sample indices after the reference's would pass 2^32 - 1 (use "
                        "another --seed)\n", cv->a.reference);
        return SN_EXIT_INPUT;
    }
    return SN_EXIT_OK;
}

/* What is about to run: the scene, the samples, the reference and the checkpoints. */
static void print_plan(const Converge *cv)
{
    const Args *a = &cv->a;
    const SnScene *s = &cv->set.scene;
    const SnImageMeta *rm = &cv->rm;
    printf("converge: %s at %dx%d, integrator %s, seed %u, samples from %llu on; reference %s", a->r.scene, s->width,
           s->height, cv->set.id.integrator, s->seed, (unsigned long long)cv->offset,
           a->reference ? a->reference : "none (the estimated error alone)");
    if (!a->reference)
        printf("\n");
    else if (rm->has_snell)
        printf(" (%llu spp, %s, seed %u)\n", (unsigned long long)rm->spp, rm->precision, rm->seed);
    else
        printf(" (no snell header: cannot check it shows this scene)\n");
    printf("checkpoints: %d per decade of %s\n", a->per_decade, a->spp ? "spp" : "rendering time");
}

/* The runs on --device, each followed by its lines: checkpoints, overhead and fit. A failed run
 * ends them, the runs so far kept for the outputs. */
static int render_runs(Converge *cv)
{
    const Args *a = &cv->a;
    SnRenderArgs ra = a->r; /* the display's frames with a channel of counts for any adaptive run */
    ra.adaptive |= a->compare_adaptive;
    int rc = sn_open_display("converge", &ra, &cv->set, &cv->a.display);
    if (rc) return rc;
    SnCl cl;
    if (sn_cl_open(a->r.device, &cl, cv->err, sizeof cv->err)) {
        fprintf(stderr, "snell: %s\n", cv->err);
        sn_display_close(cv->a.display);
        return SN_EXIT_SYSTEM;
    }
    sn_signal_note("stopping after the pass in flight: a last checkpoint, then the results (the same signal "
                     "again stops at once)");
    int status = SN_EXIT_OK;
    for (int k = 0; k < cv->nruns_asked && !sn_interrupted; ++k) {
        int use_double = a->compare_precision ? k : a->r.use_double, adaptive = a->compare_adaptive ? k : a->r.adaptive;
        int sampler = a->compare_sampler ? (k ? SN_SAMPLER_SOBOL : SN_SAMPLER_INDEPENDENT) : cv->set.features.sampler;
        int failed = run_one(&cl, &cv->set.scene, &cv->set.features, a, use_double, adaptive, sampler, cv->offset,
                             a->reference ? &cv->ref : NULL, &cv->runs[k], cv->err, sizeof cv->err);
        cv->nruns = k + 1;
        if (failed) {
            fprintf(stderr, "snell: %s\n", cv->err);
            status = SN_EXIT_SYSTEM;
            break;
        }
        const Run *run = &cv->runs[k];
        if (!a->r.quiet) {
            double all = run->render_seconds + run->overhead_seconds;
            printf("checkpoints: %zu; read-back and metrics took %.3f s, %.2f%% of the %.3f s (not counted in "
                   "seconds)\n", run->n, run->overhead_seconds, all > 0 ? 100.0 * run->overhead_seconds / all : 0.0,
                   all);
            if (run->nonfinite)
                printf("warning: %llu non-finite samples were dropped\n", (unsigned long long)run->nonfinite);
        }
        print_summary(a, run, stdout);
        fflush(stdout);
    }
    sn_cl_close(&cl);
    sn_display_close(cv->a.display);
    cv->a.display = NULL;
    return status;
}

/* After the runs: a note when the reference is too noisy for the curve's end, then the CSVs and
 * the plot of the runs there are. */
static int write_results(Converge *cv)
{
    const Args *a = &cv->a;
    const Run *runs = cv->runs;
    int nruns = cv->nruns, status = SN_EXIT_OK;
    if (nruns > 0 && !a->r.quiet && cv->rm.has_snell && runs[nruns - 1].n > 0) {
        uint64_t last = runs[nruns - 1].p[runs[nruns - 1].n - 1].spp;
        if (cv->rm.spp < 10 * last)
            printf("note: the reference has %llu spp, under 10x the %llu reached here; its own noise flattens the "
                   "end of the curve (the measured MSE is the render's plus the reference's)\n",
                   (unsigned long long)cv->rm.spp, (unsigned long long)last);
    }
    for (int k = 0; k < nruns && a->csv; ++k) {
        if (runs[k].n == 0) continue;
        if (write_csv(cv->csv_paths[k], &runs[k], cv->err, sizeof cv->err)) {
            fprintf(stderr, "snell: %s\n", cv->err);
            status = SN_EXIT_SYSTEM;
        } else if (!a->r.quiet) {
            printf("csv: %s\n", cv->csv_paths[k]);
        }
    }
    if (a->plot && nruns > 0) {
        if (write_plot(a->plot, a, cv->set.id.integrator, runs, nruns, a->reference != NULL, cv->err,
                       sizeof cv->err)) {
            fprintf(stderr, "snell: %s\n", cv->err);
            status = SN_EXIT_SYSTEM;
        } else if (!a->r.quiet) {
            printf("plot: %s\n", a->plot);
        }
    }
    return status;
}

int sn_cmd_converge(int argc, char **argv)
{
    sn_catch_signals(SN_STARTUP_NOTE); /* first: a signal during start-up stops it with a message */
    Converge converge, *cv = &converge;
    memset(cv, 0, sizeof *cv);
    if (parse(argc, argv, &cv->a)) return SN_EXIT_USAGE;
    if (cv->a.r.help) {
        converge_usage(stdout);
        return SN_EXIT_OK;
    }
    int status = check_command_line(cv);
    if (status) return status;
    if (sn_settings_load(&cv->a.r, &cv->set, cv->err, sizeof cv->err)) {
        fprintf(stderr, "snell: %s\n", cv->err);
        return SN_EXIT_INPUT;
    }
    if (cv->a.reference) status = load_reference(cv);
    if (!status) status = check_outputs(cv);
    if (!status) status = choose_sample_offset(cv);
    if (!status && !cv->a.r.quiet) print_plan(cv);
    if (!status) {
        status = render_runs(cv);
        int wrote = write_results(cv);
        if (!status) status = wrote;
    }
    if (status == SN_EXIT_OK && sn_interrupted) status = SN_EXIT_SIGNAL(sn_interrupted);
    for (int k = 0; k < 2; ++k) free(cv->runs[k].p);
    sn_image_free(&cv->ref);
    sn_settings_free(&cv->set);
    return status;
}
