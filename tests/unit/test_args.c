/*
 * Unit tests for proto/args.c, the command-line parser of all three binaries: both spellings
 * of a value, aliases, booleans with and without a value, repeated options, "--", "-" and
 * negative numbers as positionals, a subcommand stopping the options, help, a second table,
 * every type's conversion and range, and the exact wording of each error.
 */
#include "proto/args.h"

#include <stdlib.h>
#include <string.h>

#include "tests/unit/xs_test.h"

typedef struct vals {
    const char *out, *mode;
    char *state;
    bool quiet, json;
    int spp;
    double gamma;
    size_t body;
    xs_args_list_t tags;
} vals_t;

static vals_t v;

static const xs_args_opt_t table[] = {
    {"--output", "-o", XS_ARGS_STRING, &v.out, 0, 0, "OUT", "where the image goes"},
    {"--mode", NULL, XS_ARGS_STRING, &v.mode, 0, 0, "M", "gold or xs"},
    {"--state", NULL, XS_ARGS_COPY, &v.state, 0, 0, "DIR", "a folder"},
    {"--quiet", "-q", XS_ARGS_BOOL, &v.quiet, 0, 0, NULL, "say less"},
    {"--max-spp", NULL, XS_ARGS_INT, &v.spp, 1, 65535, "N", "samples"},
    {"--spp-gamma", NULL, XS_ARGS_DOUBLE, &v.gamma, 0.001, 16, "G", "exponent"},
    {"--max-body", NULL, XS_ARGS_BYTES, &v.body, 1024, 1e12, "B", "body bytes"},
    {"--tag", NULL, XS_ARGS_LIST, &v.tags, 0, 0, "T", NULL},
    {NULL, NULL, 0, NULL, 0, 0, NULL, NULL},
};

static const xs_args_opt_t globals[] = {
    {"--json", NULL, XS_ARGS_BOOL, &v.json, 0, 0, NULL, "JSON out"},
    {NULL, NULL, 0, NULL, 0, 0, NULL, NULL},
};

static xs_args_spec_t spec = {
    .prog = "xstest run",
    .synopsis = "FILE [OPTION]...",
    .opts = table,
    .more = globals,
    .more_title = "global flags",
    .max_pos = 2,
};

static const char *pos[96];
static int npos;
static xs_error_t err;

/* Parses the space-separated words of line (after a program name) against spec. */
static int run(const char *line)
{
    static char buf[1024];
    char *argv[96] = {"xstest"};
    int argc = 1;
    snprintf(buf, sizeof buf, "%s", line);
    for (char *t = strtok(buf, " "); t && argc < 95; t = strtok(NULL, " "))
        argv[argc++] = t;
    free(v.state);
    memset(&v, 0, sizeof v);
    memset(&err, 0, sizeof err);
    return xs_args_parse(&spec, argc, argv, pos, &npos, &err);
}

static void expect_error(const char *line, const char *field, const char *message)
{
    XS_CHECK_INT(run(line), XS_EUSAGE);
    XS_CHECK_INT(err.code, XS_EUSAGE);
    XS_CHECK_STR(err.field, field);
    XS_CHECK_STR(err.message, message);
}

static void test_values(void)
{
    XS_CHECK_INT(run("a.json -o x.exr --mode=gold --max-spp 64 --spp-gamma=0.5 --max-body 64M "
                     "--state s1 --state=s2 -q"),
                 0);
    XS_CHECK_INT(npos, 1);
    XS_CHECK_STR(pos[0], "a.json");
    XS_CHECK_STR(v.out, "x.exr");
    XS_CHECK_STR(v.mode, "gold");
    XS_CHECK_INT(v.spp, 64);
    XS_CHECK_NEAR(v.gamma, 0.5, 0);
    XS_CHECK(v.body == (size_t)64 << 20);
    XS_CHECK_STR(v.state, "s2"); /* the copy of the last one; the first was freed */
    XS_CHECK(v.quiet);

    XS_CHECK_INT(run("--output=a=b --mode= --max-body 2GiB --max-body=1k"), 0);
    XS_CHECK_STR(v.out, "a=b"); /* only the first '=' separates */
    XS_CHECK_STR(v.mode, "");
    XS_CHECK(v.body == 1024);
    /* An option's value may itself start with '-'. */
    XS_CHECK_INT(run("-o -"), 0);
    XS_CHECK_STR(v.out, "-");
    XS_CHECK_INT(run("--mode --quiet"), 0);
    XS_CHECK_STR(v.mode, "--quiet");
    XS_CHECK(!v.quiet);
}

static void test_bools_and_lists(void)
{
    XS_CHECK_INT(run("--quiet=false --json"), 0);
    XS_CHECK(!v.quiet);
    XS_CHECK(v.json); /* from the second table */
    XS_CHECK_INT(run("--quiet=yes"), 0);
    XS_CHECK(v.quiet);
    XS_CHECK_INT(run("--quiet=1 --quiet=0"), 0);
    XS_CHECK(!v.quiet);
    XS_CHECK_INT(run("--tag a --tag=b --tag c"), 0);
    XS_CHECK_INT(v.tags.n, 3);
    XS_CHECK_STR(v.tags.v[0], "a");
    XS_CHECK_STR(v.tags.v[2], "c");
}

static void test_positionals(void)
{
    XS_CHECK_INT(run("a -- -o --help"), XS_EUSAGE); /* three positionals, two allowed */
    XS_CHECK_STR(err.message, "unexpected argument \"--help\" (see xstest run --help)");
    spec.max_pos = -1;
    XS_CHECK_INT(run("a -- -o --help"), 0);
    XS_CHECK_INT(npos, 3);
    XS_CHECK_STR(pos[1], "-o");
    XS_CHECK_STR(pos[2], "--help");
    XS_CHECK(v.out == NULL);
    XS_CHECK_INT(run("- b"), 0); /* "-" alone names stdin */
    XS_CHECK_INT(npos, 2);
    XS_CHECK_STR(pos[0], "-");

    /* Negative numbers: an unknown option, unless the spec says they are positional. */
    expect_error("-5", "", "unknown flag -5 (see xstest run --help)");
    spec.flags = XS_ARGS_NEGATIVE_POSITIONAL;
    XS_CHECK_INT(run("ID -5 --json"), 0);
    XS_CHECK_INT(npos, 2);
    XS_CHECK_STR(pos[1], "-5");
    XS_CHECK(v.json);

    /* A subcommand: options before it are parsed, everything from it on is left alone. */
    spec.flags = XS_ARGS_STOP_AT_POSITIONAL;
    XS_CHECK_INT(run("--json status ID --frob -o x"), 0);
    XS_CHECK(v.json);
    XS_CHECK_INT(npos, 5);
    XS_CHECK_STR(pos[0], "status");
    XS_CHECK_STR(pos[2], "--frob");
    XS_CHECK_STR(pos[4], "x");
    XS_CHECK(v.out == NULL);
    spec.flags = 0;
    spec.max_pos = 2;
}

static void test_help(void)
{
    XS_CHECK_INT(run("a --help --frob"), XS_ARGS_HELP); /* stops at once */
    XS_CHECK_INT(run("-h"), XS_ARGS_HELP);
    XS_CHECK_INT(run("--frob -h"), XS_EUSAGE); /* in order: the error came first */
    XS_CHECK_INT(run("-- -h"), 0);

    char *text = NULL;
    size_t len = 0;
    FILE *fp = open_memstream(&text, &len);
    XS_CHECK(fp != NULL);
    if (!fp)
        return;
    spec.notes = "Notes go last.\n";
    xs_args_help(&spec, fp);
    spec.notes = NULL;
    fclose(fp);
    XS_CHECK_STR(text, "usage: xstest run FILE [OPTION]...\n"
                       "  -o, --output OUT         where the image goes\n"
                       "  --mode M                 gold or xs\n"
                       "  --state DIR              a folder\n"
                       "  -q, --quiet              say less\n"
                       "  --max-spp N              samples\n"
                       "  --spp-gamma G            exponent\n"
                       "  --max-body B             body bytes\n"
                       "global flags:\n"
                       "  --json                   JSON out\n"
                       "Notes go last.\n");
    free(text);
}

static void test_errors(void)
{
    expect_error("--frob", "", "unknown flag --frob (see xstest run --help)");
    expect_error("--frob=1", "", "unknown flag --frob (see xstest run --help)");
    expect_error("-o=x", "", "unknown flag -o=x (see xstest run --help)");
    expect_error("--max-spp", "--max-spp", "--max-spp: needs a value");
    expect_error("-o", "-o", "-o: needs a value");
    expect_error("--output", "--output", "--output: needs a value");
    expect_error("-q=1", "", "unknown flag -q=1 (see xstest run --help)");
    expect_error("--max-spp lots", "--max-spp",
                 "--max-spp: must be an integer in 1..65535, got \"lots\"");
    expect_error("--max-spp 0", "--max-spp",
                 "--max-spp: must be an integer in 1..65535, got \"0\"");
    expect_error("--max-spp=2.5", "--max-spp",
                 "--max-spp: must be an integer in 1..65535, got \"2.5\"");
    expect_error("--max-spp 65536", "--max-spp",
                 "--max-spp: must be an integer in 1..65535, got \"65536\"");
    expect_error("--spp-gamma inf", "--spp-gamma",
                 "--spp-gamma: must be a number in 0.001..16, got \"inf\"");
    expect_error("--spp-gamma 0", "--spp-gamma",
                 "--spp-gamma: must be a number in 0.001..16, got \"0\"");
    expect_error("--max-body 64Q", "--max-body",
                 "--max-body: must be a byte count (e.g. 65536, 64K, 64M) in 1024..1000000000000, "
                 "got \"64Q\"");
    expect_error("--max-body 1.5", "--max-body",
                 "--max-body: must be a byte count (e.g. 65536, 64K, 64M) in 1024..1000000000000, "
                 "got \"1.5\"");
    expect_error("--quiet=maybe", "--quiet", "--quiet: must be true or false, got \"maybe\"");
    expect_error("--state=", "--state", "--state: needs a non-empty value");

    char line[1024] = "";
    for (int i = 0; i <= XS_ARGS_LIST_MAX; i++)
        strcat(line, "--tag x ");
    expect_error(line, "--tag", "--tag: given more than 32 times");
}

static void test_helpers(void)
{
    long l = 0;
    double d[2] = {0};
    int r[4] = {0};
    xs_error_t e = {0};
    XS_CHECK_INT(xs_args_long("priority", "-5", -10, 10, &l, &e), 0);
    XS_CHECK_INT((int)l, -5);
    XS_CHECK_INT(xs_args_long("priority", "5x", -10, 10, &l, &e), XS_EUSAGE);
    XS_CHECK_STR(e.message, "priority: must be an integer in -10..10, got \"5x\"");
    XS_CHECK_STR(e.field, "priority");

    XS_CHECK_INT(xs_args_doubles("--weights", "0.25,1e-3", d, 2, NULL), 0);
    XS_CHECK_NEAR(d[1], 1e-3, 0);
    memset(&e, 0, sizeof e);
    XS_CHECK_INT(xs_args_doubles("--weights", "0.5", d, 2, &e), XS_EUSAGE);
    XS_CHECK_STR(e.message, "--weights: must be 2 comma-separated finite numbers, got \"0.5\"");
    memset(&e, 0, sizeof e);
    XS_CHECK_INT(xs_args_doubles("--weights", "0.5,nan", d, 2, &e), XS_EUSAGE);
    memset(&e, 0, sizeof e);
    XS_CHECK_INT(xs_args_doubles("--exposure", "x", d, 1, &e), XS_EUSAGE);
    XS_CHECK_STR(e.message, "--exposure: must be a finite number, got \"x\"");

    XS_CHECK_INT(xs_args_ints("--tile", "0,0,64,-1", r, 4, -1000, 1000, NULL), 0);
    XS_CHECK_INT(r[3], -1);
    memset(&e, 0, sizeof e);
    XS_CHECK_INT(xs_args_ints("--tile", "0,0,64", r, 4, 0, 9, &e), XS_EUSAGE);
    XS_CHECK_STR(e.message, "--tile: must be 4 comma-separated integers in 0..9, got \"0,0,64\"");
    XS_CHECK_INT(xs_args_ints("--tile", "0,0,64,64,", r, 4, 0, 100, NULL), XS_EUSAGE);

    /* xs_args_set names where a value came from: a config file line. */
    int workers = 0;
    xs_args_opt_t o = {"--workers", NULL, XS_ARGS_INT, &workers, 1, 1024, "N", "workers"};
    memset(&e, 0, sizeof e);
    XS_CHECK_INT(xs_args_set(&o, "0", "xsd.conf:3", &e), XS_EUSAGE);
    XS_CHECK_STR(e.message, "xsd.conf:3: must be an integer in 1..1024, got \"0\"");
    XS_CHECK_INT(xs_args_set(&o, "8", "xsd.conf:3", NULL), 0);
    XS_CHECK_INT(workers, 8);
    XS_CHECK(xs_args_find(table, globals, "--json") == &globals[0]);
    XS_CHECK(xs_args_find(table, globals, "-q") == &table[3]);
    XS_CHECK(xs_args_find(table, NULL, "--json") == NULL);
}

int main(void)
{
    XS_RUN(test_values);
    XS_RUN(test_bools_and_lists);
    XS_RUN(test_positionals);
    XS_RUN(test_help);
    XS_RUN(test_errors);
    XS_RUN(test_helpers);
    free(v.state);
    return xs_test_finish();
}
