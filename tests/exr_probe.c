/* exr_probe.c — prints an EXR's size, snell header and pixel statistics, for shell tests; a second
 * line the variance layer's mean and the estimated error (snell:estRMSE, snell:estRelMSE); a third
 * the spp channel's mean, least and largest count ("none" without one) and a hash of every pixel
 * value's bits (R, G, B, the variance layer, the counts), for tests of bit equality; with a variance
 * layer, a fourth: the ideal relMSE gain of adaptive sampling on the image (adaptive.h). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>

#include "adaptive.h"
#include "image.h"

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: exr_probe FILE.exr\n");
        return 2;
    }
    SnImage img;
    SnImageMeta m;
    char err[512];
    if (sn_exr_read(argv[1], &img, &m, err, sizeof err)) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    double sum = 0;
    long nonfinite = 0;
    for (long i = 0; i < (long)img.width * img.height * 3; ++i) {
        if (isfinite(img.rgb[i]))
            sum += img.rgb[i];
        else
            ++nonfinite;
    }
    printf("width=%d height=%d spp=%llu seed=%u seconds=%.3f precision=%s scene=%s nonfinite=%ld mean=%.6g "
           "integrator=%s max_depth=%u\n",
           img.width, img.height, (unsigned long long)m.spp, m.seed, m.seconds, m.precision, m.scene, nonfinite,
           sum / ((double)img.width * img.height * 3), m.integrator, m.max_depth);
    /* a second line: the variance layer (its mean) and the header's estimates, "none" when absent */
    double vsum = 0;
    for (long i = 0; img.var && i < (long)img.width * img.height * 3; ++i) vsum += img.var[i];
    if (img.var)
        printf("variance=%.6g", vsum / ((double)img.width * img.height * 3));
    else
        printf("variance=none");
    if (m.has_est)
        printf(" est_rmse=%.6g est_relmse=%.6g\n", m.est_rmse, m.est_relmse);
    else
        printf(" est=none\n");
    size_t npix = (size_t)img.width * (size_t)img.height;
    uint64_t h = 14695981039346656037ull; /* FNV-1a over the bytes of every plane */
    const unsigned char *planes[3] = {(const unsigned char *)img.rgb, (const unsigned char *)img.var,
                                      (const unsigned char *)img.spp};
    size_t bytes[3] = {npix * 3 * sizeof(float), npix * 3 * sizeof(float), npix * sizeof(uint32_t)};
    for (int k = 0; k < 3; ++k)
        for (size_t i = 0; planes[k] && i < bytes[k]; ++i) h = (h ^ planes[k][i]) * 1099511628211ull;
    if (img.spp) {
        double total = 0;
        uint32_t lo = UINT32_MAX, hi = 0;
        for (size_t i = 0; i < npix; ++i) {
            total += img.spp[i];
            lo = img.spp[i] < lo ? img.spp[i] : lo;
            hi = img.spp[i] > hi ? img.spp[i] : hi;
        }
        printf("spp_mean=%.6f spp_min=%u spp_max=%u", total / (double)npix, lo, hi);
    } else
        printf("spp_channel=none");
    printf(" hash=%016llx\n", (unsigned long long)h);
    if (img.var) printf("ideal_gain=%.4f\n", sn_adaptive_ideal_gain(&img, m.spp));
    sn_image_free(&img);
    return 0;
}
