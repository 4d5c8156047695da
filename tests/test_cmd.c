/* test_cmd.c — the command layer's helpers without a device: number syntax and formatting as the
 * messages print them. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "cmd_util.h"
#include "harness.h"
#include "launcher.h"
#include "util.h"


/* Numbers echoed in messages: the shortest text that reads back as the same double. */
static void test_shortest_reals(void)
{
    static const struct { double v; const char *want; } cases[] = {
        {-0.1, "-0.1"}, {0.5, "0.5"}, {1e-3, "0.001"}, {1e15, "1e+15"}, {4294967295.0, "4294967295"}, {100, "100"}, {1e5, "100000"}, {12345.6, "12345.6"},
        {1.0 / 3.0, "0.3333333333333333"}, {0.1 + 0.2, "0.30000000000000004"}, {5e-324, "5e-324"}};
    for (size_t i = 0; i < sizeof cases / sizeof *cases; ++i) {
        char buf[64];
        sn_fmt_real(buf, sizeof buf, cases[i].v);
        CHECK(strcmp(buf, cases[i].want) == 0, "sn_fmt_real(%.17g) = %s, want %s", cases[i].v, buf, cases[i].want);
        CHECK(strtod(buf, NULL) == cases[i].v, "%s does not read back", buf);
    }
}

/* The command line takes numbers as a scene file writes them (JSON's grammar). */
static void test_number_syntax(void)
{
    static const char *const ok[] = {"0", "7", "-3", "4294967295", "100", "1e2", "100.0", "0.5", "-0.25", "1e-3",
                                     "2E+9", "10", "1.5e2"};
    static const char *const bad[] = {"", "0x10", "+5", " 5", "5 ", "08", "-", "1_0", "inf", "nan", ".5", "5.",
                                      "0x1p3", "infinity", "1e", "1e+", "+1", "--1", "1.2.3", "01.5", " 1"};
    for (size_t i = 0; i < sizeof ok / sizeof *ok; ++i) CHECK(sn_json_number_syntax(ok[i]), "'%s' refused", ok[i]);
    for (size_t i = 0; i < sizeof bad / sizeof *bad; ++i) CHECK(!sn_json_number_syntax(bad[i]), "'%s' accepted", bad[i]);
}

/* Outputs against inputs: the same file by device and inode where it exists, by resolved path where
 * it does not. */
static void test_same_file(void)
{
    char dir[] = "/tmp/snell-cmd-XXXXXX";
    REQUIRE(mkdtemp(dir), "mkdtemp");
    char cwd[4096];
    REQUIRE(getcwd(cwd, sizeof cwd) && chdir(dir) == 0, "chdir %s", dir);
    FILE *f = fopen("scene.json", "w");
    if (f) fclose(f);
    CHECK(mkdir("sub", 0755) == 0 && symlink("scene.json", "link.json") == 0 && link("scene.json", "hard.json") == 0
              && symlink("sub", "sublink") == 0,
          "fixtures");
    static const char *const same[][2] = {
        {"scene.json", "scene.json"}, {"scene.json", "./scene.json"}, {"scene.json", "sub/../scene.json"},
        {"scene.json", "link.json"},  {"scene.json", "hard.json"},    {"new.exr", "./new.exr"},
        {"new.exr", "sub/../new.exr"}, {"sub/new.exr", "sublink/new.exr"}, {"sub//new.exr", "sub/./new.exr"},
        {"missing/a.exr", "missing/../missing/a.exr"}};
    static const char *const differ[][2] = {
        {"scene.json", "new.exr"}, {"new.exr", "sub/new.exr"}, {"a.exr", "b.exr"}, {"scene.json", "sub/scene.json"}};
    for (size_t i = 0; i < sizeof same / sizeof *same; ++i)
        CHECK(sn_same_file(same[i][0], same[i][1]), "%s and %s should be the same file", same[i][0], same[i][1]);
    for (size_t i = 0; i < sizeof differ / sizeof *differ; ++i)
        CHECK(!sn_same_file(differ[i][0], differ[i][1]), "%s and %s are different files", differ[i][0], differ[i][1]);
    char abs[8192];
    snprintf(abs, sizeof abs, "%s/new.exr", dir);
    CHECK(sn_same_file(abs, "new.exr"), "an absolute and a relative spelling of new.exr");

    const SnNamedPath in[] = {{"the scene", "scene.json"}};
    const SnNamedPath ok[] = {{"-o", "out.exr"}, {"--png", NULL}}, bad_in[] = {{"-o", "link.json"}},
                      bad_out[] = {{"-o", "out.exr"}, {"--png", "./out.exr"}};
    char err[512] = "";
    CHECK(sn_check_distinct_files(in, 1, ok, 2, err, sizeof err) == 0, "distinct outputs refused: %s", err);
    CHECK(sn_check_distinct_files(in, 1, bad_in, 1, err, sizeof err) == -1 &&
              strcmp(err, "-o link.json is the same file as the scene scene.json: an output must not overwrite an "
                          "input") == 0,
          "output = input: %s", err);
    CHECK(sn_check_distinct_files(in, 1, bad_out, 2, err, sizeof err) == -1 &&
              strcmp(err, "--png ./out.exr is the same file as -o out.exr: give each output its own path") == 0,
          "two outputs one file: %s", err);
    if (chdir(cwd) != 0) CHECK(0, "chdir back");
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    if (system(cmd) != 0) fprintf(stderr, "cannot remove %s\n", dir);
}

/* A build without MPI started by a launcher: alone only when the job is known to be one rank. */
static void test_launcher(void)
{
    static const char *const vars[] = {"OMPI_COMM_WORLD_SIZE", "OMPI_COMM_WORLD_RANK", "PMI_SIZE", "PMI_RANK",
                                       "PMIX_RANK", "SLURM_STEP_NUM_TASKS"};
    static const struct { const char *set[3][2]; int want; const char *says; } cases[] = {
        {{{NULL, NULL}}, 0, NULL},
        {{{"OMPI_COMM_WORLD_SIZE", "1"}, {"OMPI_COMM_WORLD_RANK", "0"}}, 0, NULL},
        {{{"OMPI_COMM_WORLD_SIZE", "3"}, {"OMPI_COMM_WORLD_RANK", "0"}}, -1, "one of 3 MPI ranks"},
        {{{"OMPI_COMM_WORLD_SIZE", "3"}, {"OMPI_COMM_WORLD_RANK", "2"}}, -2, "one of 3 MPI ranks"},
        {{{"PMI_SIZE", "2"}, {"PMI_RANK", "0"}}, -1, "one of 2 MPI ranks"},
        /* PMIx alone says no size: every rank would render and write the same file */
        {{{"PMIX_RANK", "0"}}, -1, "(PMIX_RANK) that does not say the job's size"},
        {{{"PMIX_RANK", "1"}}, -2, "does not say the job's size"},
        {{{"PMIX_RANK", "0"}, {"SLURM_STEP_NUM_TASKS", "4"}}, -1, "one of 4 MPI ranks"},
        {{{"PMIX_RANK", "0"}, {"SLURM_STEP_NUM_TASKS", "1"}}, 0, NULL},
    };
    for (size_t i = 0; i < sizeof cases / sizeof *cases; ++i) {
        for (size_t v = 0; v < sizeof vars / sizeof *vars; ++v) unsetenv(vars[v]);
        for (int k = 0; k < 3 && cases[i].set[k][0]; ++k) setenv(cases[i].set[k][0], cases[i].set[k][1], 1);
        char err[512] = "";
        int speak = -1, rc = sn_mpi_alone(&speak, err, sizeof err);
        rc = rc == 0 ? 0 : speak ? -1 : -2; /* -1: this rank says why, -2: another does */
        CHECK(rc == cases[i].want && (!cases[i].says || strstr(err, cases[i].says)), "launcher case %zu: %d (%s)", i, rc,
              err);
    }
    for (size_t v = 0; v < sizeof vars / sizeof *vars; ++v) unsetenv(vars[v]);
}

int main(void)
{
    test_launcher();
    test_shortest_reals();
    test_number_syntax();
    test_same_file();
    return th_exit_status();
}
