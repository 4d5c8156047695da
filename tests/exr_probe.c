/* exr_probe.c — prints an EXR's size, snell header and pixel statistics, for shell tests; a second
 * line the variance layer's mean and the estimated error (snell:estRMSE, snell:estRelMSE). */
#include <math.h>
#include <stdio.h>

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
    sn_image_free(&img);
    return 0;
}
