/* cmd_merge.c — `snell merge A.exr B.exr ... -o OUT.exr`: partial renders of one scene (pieces a
 * batch scheduler handed out with --sample-offset, resumed references, MPI jobs) combined into
 * one image weighted by their spp, refusing inputs that are not parts of the same render. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "estimate.h"
#include "merge.h"
#include "session.h"
#include "util.h"

static void merge_usage(FILE *f)
{
    fprintf(f,
            "usage: snell merge A.exr [B.exr ...] -o OUT.exr [options]\n"
            "\n"
            "Combines partial renders of one scene into one image: each pixel is the sum of all the\n"
            "inputs' samples over their total count, i.e. the inputs' means weighted by the spp in\n"
            "their headers. The inputs must be snell renders of the same scene, size, max depth,\n"
            "integrator, seed and precision, and their sample ranges (snell:sampleRanges; older files:\n"
            "snell:sampleOffset and snell:spp) must not overlap; they need not be contiguous. Pieces\n"
            "rendered with `snell render --sample-offset K --spp N` for disjoint K..K+N-1 merge into\n"
            "the image one render of all their samples gives, up to float rounding. The output\n"
            "records the union of the ranges and the total spp, so merged images merge again.\n"
            "The variance layers combine too: each input's sum of squares is rebuilt from its mean,\n"
            "variance of the mean and spp, so the merged variance and estimated error are those of\n"
            "one render of all the samples; if any input has no variance layer (an older file, or 1\n"
            "spp), the output has none and no estimate. Sobol parts carry their odd-indexed samples'\n"
            "means (odd.R/G/B) instead, whose sums merge likewise; a merged sobol image with per-pixel\n"
            "counts from several parts keeps its estimate but not that layer, so it merges again\n"
            "without one.\n"
            "\n"
            "options:\n"
            "  -o, --output PATH     the merged EXR (required; not one of the inputs)\n"
            "      --png PATH        also write an sRGB PNG preview\n"
            "      --exposure EV     preview exposure in stops (default 0)\n"
            "  -q, --quiet           no summary line\n"
            "  -h, --help            this help\n"
            "\n"
            "A refused input is named in a one-line message and nothing is written.\n"
            "exit status: 0 ok, 1 bad input (unreadable, not a snell render, another scene, size, depth,\n"
            "integrator, seed or precision, overlapping samples), 2 usage, 3 system failure\n");
}

/* The command line: render's -o, --png, --exposure and -q, then the inputs. 0 ok (a->help:
 * --help), -1 after a usage message. */
static int parse(int argc, char **argv, SnRenderArgs *a, int *first_input)
{
    if (sn_parse_command_line(argc, argv, "merge", SN_CMD_MERGE, NULL, 0, NULL, NULL, a, first_input)) return -1;
    if (a->help) return 0;
    if (*first_input >= argc) {
        fprintf(stderr, "snell merge: expected the images to merge (see snell merge --help)\n");
        return -1;
    }
    if (!a->output) {
        fprintf(stderr, "snell merge: give the output with -o OUT.exr (see snell merge --help)\n");
        return -1;
    }
    return 0;
}

/* A merge: its inputs, every input's header (kept to name the earlier input an overlapping one
 * clashes with), the union of their sample ranges in out, and the sums of their samples. Each step
 * below prints its own message and returns the exit status. */
typedef struct {
    char **inputs;
    int n;
    SnImageMeta *metas, *out;
    SnSampleRange *mine; /* the sample ranges of the input being added */
    SnSums sums;
    SnImage img; /* the input being added; at the end, the merged image */
    int width, height;
    double seconds; /* the inputs' rendering seconds, summed */
} Merge;

/* No output may be an input (they are read before the output is written, but an input replaced is
 * work lost), and the outputs can be created. */
static int check_outputs(const SnRenderArgs *a, char **inputs, int n)
{
    SnNamedPath *in = malloc((size_t)n * sizeof *in);
    if (!in) {
        fprintf(stderr, "snell: out of memory\n");
        return SN_EXIT_SYSTEM;
    }
    for (int i = 0; i < n; ++i) in[i] = (SnNamedPath){"the input", inputs[i]};
    int bad = sn_check_image_outputs("merge", in, n, a, a->output);
    free(in);
    if (bad) return SN_EXIT_USAGE;
    char err[1024];
    if (sn_check_writable(a->output, err, sizeof err) || (a->png && sn_check_writable(a->png, err, sizeof err))) {
        fprintf(stderr, "snell: %s\n", err);
        return SN_EXIT_INPUT;
    }
    return SN_EXIT_OK;
}

static int merge_alloc(Merge *m)
{
    m->metas = malloc((size_t)m->n * sizeof *m->metas);
    m->out = malloc(sizeof *m->out);
    m->mine = malloc(SN_MAX_SAMPLE_RANGES * sizeof *m->mine);
    if (!m->metas || !m->out || !m->mine) {
        fprintf(stderr, "snell: out of memory\n");
        return SN_EXIT_SYSTEM;
    }
    memset(m->out, 0, sizeof *m->out);
    return SN_EXIT_OK;
}

static void merge_free(Merge *m)
{
    sn_image_free(&m->img);
    sn_sums_free(&m->sums);
    free(m->metas);
    free(m->out);
    free(m->mine);
}

/* Input i's header, with nr its sample ranges (-1: malformed): a snell render with samples, of the
 * same render as the first input. */
static int check_input(const Merge *m, int i, int nr)
{
    const char *path = m->inputs[i];
    const SnImageMeta *meta = &m->metas[i];
    char va[128], vb[128];
    const char *what = NULL;
    if (!meta->has_snell) {
        fprintf(stderr, "snell: %s: not a snell render (no snell:spp in its header)\n", path);
        return SN_EXIT_INPUT;
    }
    if (meta->spp == 0) {
        fprintf(stderr, "snell: %s: holds no samples (snell:spp is 0)\n", path);
        return SN_EXIT_INPUT;
    }
    if (nr < 0) {
        fprintf(stderr, "snell: %s: malformed snell:sampleRanges (the ranges must be ascending, "
                        "disjoint and add up to snell:spp)\n", path);
        return SN_EXIT_INPUT;
    }
    if (i > 0 && (what = sn_meta_mismatch(m->img.width, m->img.height, meta, m->width, m->height, &m->metas[0], 0, va,
                                          vb, sizeof va))) {
        fprintf(stderr, "snell: %s: its %s is %s, %s's is %s; only parts of one render merge\n", path, what, va,
                m->inputs[0], vb);
        return SN_EXIT_INPUT;
    }
    return SN_EXIT_OK;
}

/* Input i's range mine overlaps the samples of an earlier input: names that input and its range
 * (clash: the overlapped part of the union, for a file whose own ranges are not found). */
static void report_clash(const Merge *m, int i, SnSampleRange mine, SnSampleRange clash)
{
    const char *other = m->inputs[0];
    SnSampleRange theirs = clash, single;
    for (int j = 0; j < i; ++j) {
        const SnSampleRange *rj = m->metas[j].ranges;
        int nj = m->metas[j].n_ranges;
        if (nj == 0) { /* a file without snell:sampleRanges */
            single = (SnSampleRange){m->metas[j].sample_offset, sn_meta_sample_end(&m->metas[j])};
            rj = &single;
            nj = 1;
        }
        for (int q = 0; q < nj; ++q)
            if (rj[q].begin < mine.end && mine.begin < rj[q].end) {
                other = m->inputs[j];
                theirs = rj[q];
                j = i;
                break;
            }
    }
    char ta[64], tb[64];
    sn_range_text(mine, ta, sizeof ta);
    sn_range_text(theirs, tb, sizeof tb);
    fprintf(stderr, "snell: %s: its samples %s overlap %s's samples %s (same seed); merged "
                    "parts must hold disjoint samples\n", m->inputs[i], ta, other, tb);
}

/* Input i's nr sample ranges into the union: none may overlap it. */
static int add_ranges(Merge *m, int i, int nr)
{
    for (int k = 0; k < nr; ++k) {
        SnSampleRange clash;
        int added = sn_ranges_add(m->out->ranges, &m->out->n_ranges, m->mine[k], &clash);
        if (added == -2) {
            fprintf(stderr, "snell: %s: the merged samples would need more than %d disjoint ranges\n", m->inputs[i],
                    SN_MAX_SAMPLE_RANGES);
            return SN_EXIT_INPUT;
        }
        if (added == -1) {
            report_clash(m, i, m->mine[k], clash);
            return SN_EXIT_INPUT;
        }
    }
    return SN_EXIT_OK;
}

/* Reads input i, checks it and adds its samples: the first sets the size and the identity. */
static int add_input(Merge *m, int i)
{
    char err[1024];
    SnImageMeta *meta = &m->metas[i];
    if (sn_exr_read(m->inputs[i], &m->img, meta, err, sizeof err)) {
        fprintf(stderr, "snell: %s\n", err);
        return SN_EXIT_INPUT;
    }
    int nr = sn_meta_ranges(meta, m->mine), status = check_input(m, i, nr);
    if (status) return status;
    if (i == 0) {
        m->width = m->img.width;
        m->height = m->img.height;
        *m->out = *meta;
        m->out->n_ranges = 0;
        if (sn_sums_init(&m->sums, m->width, m->height)) {
            fprintf(stderr, "snell: out of memory for a %dx%d image\n", m->width, m->height);
            return SN_EXIT_SYSTEM;
        }
    }
    if ((status = add_ranges(m, i, nr))) return status;
    /* sobol: the estimate comes from the two replicates' means, each part's odd.R/G/B layer */
    if (meta->sampler[0] ? sn_sums_add_sobol(&m->sums, &m->img, meta->spp, m->mine, nr)
                         : sn_sums_add_mean(&m->sums, &m->img, meta->spp)) {
        fprintf(stderr, "snell: out of memory for a %dx%d image\n", m->width, m->height);
        return SN_EXIT_SYSTEM;
    }
    m->seconds += meta->seconds;
    sn_image_free(&m->img);
    return SN_EXIT_OK;
}

/* The merged image, its header (the union of the ranges, the seconds summed) and its estimate, to
 * -o (and --png). */
static int write_merged(Merge *m, const SnRenderArgs *a)
{
    SnImageMeta *out = m->out;
    sn_meta_set_ranges(out, out->ranges, out->n_ranges);
    out->seconds = m->seconds;
    snprintf(out->version, sizeof out->version, "%s", SNELL_VERSION);
    /* sobol's odd layer where a later merge can count each pixel's odd samples from the ranges: a
     * uniform image, or one part's counts (each pixel's samples a prefix of its one range) */
    int odd = m->sums.sobol && m->sums.has_sq && (!m->sums.n || m->n == 1);
    if (sn_image_alloc(&m->img, m->width, m->height) || (m->sums.has_sq && sn_image_alloc_var(&m->img)) ||
        (m->sums.n && sn_image_alloc_spp(&m->img)) || (odd && sn_image_alloc_odd(&m->img))) {
        fprintf(stderr, "snell: out of memory for a %dx%d image\n", m->width, m->height);
        return SN_EXIT_SYSTEM;
    }
    sn_sums_mean(&m->sums, &m->img); /* and the variance of the mean when every part has its squares */
    sn_estimate_into_meta(&m->img, out);
    char err[1024];
    if (sn_exr_write(a->output, &m->img, out, err, sizeof err) ||
        (a->png && sn_png_write(a->png, &m->img, a->exposure, err, sizeof err))) {
        fprintf(stderr, "snell: %s\n", err);
        return SN_EXIT_SYSTEM;
    }
    return SN_EXIT_OK;
}

/* The summary line: the inputs, the spp, the samples and the estimate. */
static void report(const Merge *m, const SnRenderArgs *a)
{
    const SnImageMeta *out = m->out;
    char r0[64], more[64] = "";
    sn_range_text(out->ranges[0], r0, sizeof r0);
    if (out->n_ranges > 1) snprintf(more, sizeof more, " and %d more disjoint ranges", out->n_ranges - 1);
    char est[128];
    snprintf(est, sizeof est, " (no estimate: %s)",
             out->sampler[0] ? "a sobol input has no variance and odd.R/G/B layers" : "an input has no variance layer");
    if (out->has_est) snprintf(est, sizeof est, " (est. RMSE %.4g relMSE %.4g)", out->est_rmse, out->est_relmse);
    char spp[96];
    snprintf(spp, sizeof spp, "%llu spp", (unsigned long long)out->spp);
    if (m->sums.n) { /* per-pixel counts: their mean, and the header's spp is the largest */
        double total = 0.0;
        for (size_t p = 0; p < (size_t)m->width * (size_t)m->height; ++p) total += (double)m->sums.n[p];
        snprintf(spp, sizeof spp, "%.1f spp a pixel on average (adaptive)", total / ((double)m->width * m->height));
    }
    fprintf(stderr, "merged %d image%s: %s at %dx%d, samples %s%s -> %s%s\n", m->n, m->n == 1 ? "" : "s", spp,
            m->width, m->height, r0, more, a->output, est);
}

int sn_cmd_merge(int argc, char **argv)
{
    sn_catch_signals_fatal(); /* a signal ends it at once, leaving no temporary file */
    SnRenderArgs a;
    int first = 0;
    if (parse(argc, argv, &a, &first)) return SN_EXIT_USAGE;
    if (a.help) {
        merge_usage(stdout);
        return SN_EXIT_OK;
    }
    Merge m;
    memset(&m, 0, sizeof m);
    m.inputs = argv + first;
    m.n = argc - first;
    int status = check_outputs(&a, m.inputs, m.n);
    if (status) return status;
    status = merge_alloc(&m);
    for (int i = 0; i < m.n && !status; ++i) status = add_input(&m, i);
    if (!status) status = write_merged(&m, &a);
    if (!status && !a.quiet) report(&m, &a);
    merge_free(&m);
    return status;
}
