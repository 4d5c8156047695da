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
            "spp), the output has none and no estimate.\n"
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
    int n = argc - first;
    /* no output may be an input: they are read before the output is written, but an input replaced
     * is work lost */
    SnNamedPath *in = malloc((size_t)n * sizeof *in);
    if (!in) {
        fprintf(stderr, "snell: out of memory\n");
        return SN_EXIT_SYSTEM;
    }
    for (int i = 0; i < n; ++i) in[i] = (SnNamedPath){"the input", argv[first + i]};
    int bad = sn_check_image_outputs("merge", in, n, &a, a.output);
    free(in);
    if (bad) return SN_EXIT_USAGE;
    char err[1024];
    if (sn_check_writable(a.output, err, sizeof err) || (a.png && sn_check_writable(a.png, err, sizeof err))) {
        fprintf(stderr, "snell: %s\n", err);
        return SN_EXIT_INPUT;
    }
    /* Every input's header is kept, to name the earlier input an overlapping one clashes with. */
    SnImageMeta *metas = malloc((size_t)n * sizeof *metas), *out = malloc(sizeof *out);
    SnSampleRange *mine = malloc(SN_MAX_SAMPLE_RANGES * sizeof *mine);
    SnSums sums = {0};
    SnImage img = {0};
    int status = SN_EXIT_OK, width = 0, height = 0;
    if (!metas || !out || !mine) {
        fprintf(stderr, "snell: out of memory\n");
        status = SN_EXIT_SYSTEM;
        goto done;
    }
    memset(out, 0, sizeof *out);
    double seconds = 0;
    for (int i = 0; i < n && status == SN_EXIT_OK; ++i) {
        const char *path = argv[first + i];
        SnImageMeta *m = &metas[i];
        if (sn_exr_read(path, &img, m, err, sizeof err)) {
            fprintf(stderr, "snell: %s\n", err);
            status = SN_EXIT_INPUT;
            break;
        }
        int nr = sn_meta_ranges(m, mine);
        char va[128], vb[128];
        const char *what = NULL;
        if (!m->has_snell) {
            fprintf(stderr, "snell: %s: not a snell render (no snell:spp in its header)\n", path);
            status = SN_EXIT_INPUT;
        } else if (m->spp == 0) {
            fprintf(stderr, "snell: %s: holds no samples (snell:spp is 0)\n", path);
            status = SN_EXIT_INPUT;
        } else if (nr < 0) {
            fprintf(stderr, "snell: %s: malformed snell:sampleRanges (the ranges must be ascending, "
                            "disjoint and add up to snell:spp)\n", path);
            status = SN_EXIT_INPUT;
        } else if (i > 0 && (what = sn_meta_mismatch(img.width, img.height, m, width, height, &metas[0], 0, va, vb,
                                                      sizeof va))) {
            fprintf(stderr, "snell: %s: its %s is %s, %s's is %s; only parts of one render merge\n", path,
                    what, va, argv[first], vb);
            status = SN_EXIT_INPUT;
        }
        if (status != SN_EXIT_OK) break;
        if (i == 0) {
            width = img.width;
            height = img.height;
            *out = *m;
            out->n_ranges = 0;
            if (sn_sums_init(&sums, width, height)) {
                fprintf(stderr, "snell: out of memory for a %dx%d image\n", width, height);
                status = SN_EXIT_SYSTEM;
                break;
            }
        }
        for (int k = 0; k < nr && status == SN_EXIT_OK; ++k) {
            SnSampleRange clash;
            int added = sn_ranges_add(out->ranges, &out->n_ranges, mine[k], &clash);
            if (added == -2) {
                fprintf(stderr, "snell: %s: the merged samples would need more than %d disjoint ranges\n",
                        path, SN_MAX_SAMPLE_RANGES);
                status = SN_EXIT_INPUT;
            } else if (added == -1) {
                /* name the earlier input (and its range) the clash comes from */
                const char *other = argv[first];
                SnSampleRange theirs = clash, single;
                for (int j = 0; j < i; ++j) {
                    const SnSampleRange *rj = metas[j].ranges;
                    int nj = metas[j].n_ranges;
                    if (nj == 0) { /* a file without snell:sampleRanges */
                        single = (SnSampleRange){metas[j].sample_offset, sn_meta_sample_end(&metas[j])};
                        rj = &single;
                        nj = 1;
                    }
                    for (int q = 0; q < nj; ++q)
                        if (rj[q].begin < mine[k].end && mine[k].begin < rj[q].end) {
                            other = argv[first + j];
                            theirs = rj[q];
                            j = i;
                            break;
                        }
                }
                char ta[64], tb[64];
                sn_range_text(mine[k], ta, sizeof ta);
                sn_range_text(theirs, tb, sizeof tb);
                fprintf(stderr, "snell: %s: its samples %s overlap %s's samples %s (same seed); merged "
                                "parts must hold disjoint samples\n", path, ta, other, tb);
                status = SN_EXIT_INPUT;
            }
        }
        if (status != SN_EXIT_OK) break;
        if (m->sampler[0]) { /* sobol: the variance needs each part's odd samples' means, which no layer
                                holds yet (issue 27): the means merge, the estimate does not */
            free(img.var);
            img.var = NULL;
        }
        if (sn_sums_add_mean(&sums, &img, m->spp)) {
            fprintf(stderr, "snell: out of memory for a %dx%d image\n", width, height);
            status = SN_EXIT_SYSTEM;
            break;
        }
        seconds += m->seconds;
        sn_image_free(&img);
    }
    if (status == SN_EXIT_OK) {
        sn_meta_set_ranges(out, out->ranges, out->n_ranges);
        out->seconds = seconds;
        snprintf(out->version, sizeof out->version, "%s", SNELL_VERSION);
        if (sn_image_alloc(&img, width, height) || (sums.has_sq && sn_image_alloc_var(&img)) ||
            (sums.n && sn_image_alloc_spp(&img))) {
            fprintf(stderr, "snell: out of memory for a %dx%d image\n", width, height);
            status = SN_EXIT_SYSTEM;
        }
    }
    if (status == SN_EXIT_OK) {
        sn_sums_mean(&sums, &img); /* and the variance of the mean when every part has its squares */
        sn_estimate_into_meta(&img, out);
        if (sn_exr_write(a.output, &img, out, err, sizeof err) ||
            (a.png && sn_png_write(a.png, &img, a.exposure, err, sizeof err))) {
            fprintf(stderr, "snell: %s\n", err);
            status = SN_EXIT_SYSTEM;
        }
    }
    if (status == SN_EXIT_OK && !a.quiet) {
        char r0[64], more[64] = "";
        sn_range_text(out->ranges[0], r0, sizeof r0);
        if (out->n_ranges > 1) snprintf(more, sizeof more, " and %d more disjoint ranges", out->n_ranges - 1);
        char est[128];
        snprintf(est, sizeof est, " (no estimate: %s)",
                 out->sampler[0] ? "sobol parts merge without their variance" : "an input has no variance layer");
        if (out->has_est) snprintf(est, sizeof est, " (est. RMSE %.4g relMSE %.4g)", out->est_rmse, out->est_relmse);
        char spp[96];
        snprintf(spp, sizeof spp, "%llu spp", (unsigned long long)out->spp);
        if (sums.n) { /* per-pixel counts: their mean, and the header's spp is the largest */
            double total = 0.0;
            for (size_t p = 0; p < (size_t)width * (size_t)height; ++p) total += (double)sums.n[p];
            snprintf(spp, sizeof spp, "%.1f spp a pixel on average (adaptive)", total / ((double)width * height));
        }
        fprintf(stderr, "merged %d image%s: %s at %dx%d, samples %s%s -> %s%s\n", n, n == 1 ? "" : "s", spp,
                width, height, r0, more, a.output, est);
    }
done:
    sn_image_free(&img);
    sn_sums_free(&sums);
    free(metas);
    free(out);
    free(mine);
    return status;
}
