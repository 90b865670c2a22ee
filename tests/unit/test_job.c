/*
 * Unit tests for proto/job.c: valid inline and scene_path jobs get the documented defaults,
 * the stored forms (xs_job_to_json, scene_json, xs_job_scene_text) are canonical and round
 * trip, film overrides reach the scene the worker reads, and every kind of bad input of the
 * farm's job API is refused with its code, its HTTP status and the exact field.
 *
 * The scene root is built under a fresh mkdtemp folder: a valid scene with a mesh and a grid
 * (stand-in asset files: the parser only checks that they exist), a scene in a subfolder that
 * names assets through "..", broken and oversized scenes, a folder named like a scene, and
 * symlinks pointing inside and outside the root. JSON here is written with single quotes,
 * which dq() turns into double quotes.
 */
#include <errno.h>
#include <ftw.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "proto/error.h"
#include "proto/job.h"
#include "proto/scene.h"
#include "tests/unit/xs_test.h"

static char tmp_dir[1024];
static char root[1100];

#define SCENE_A                                                                                    \
    "{'film':{'width':64,'height':48,'seed':3},"                                                   \
    "'camera':{'eye':[0,1,5],'look_at':[0,1,0],'fov_deg':40},"                                     \
    "'materials':{'red':{'type':'diffuse','albedo':[0.8,0.1,0.1]},'grey':{'type':'diffuse'}},"     \
    "'shapes':[{'type':'sphere','center':[0,1,0],'radius':1,'material':'red'},"                    \
    "{'type':'mesh','file':'assets/tri.ply','material':'grey'}],"                                  \
    "'lights':[{'type':'point','position':[0,4,0],'intensity':[50,50,50]}],"                       \
    "'media':[{'sigma_a':[0.01,0.01,0.01],'sigma_s':[0.1,0.1,0.1],"                                \
    "'density':{'type':'grid','file':'assets/fog.nvdb'}}]}"

/* The same scene from a subfolder: its assets are one level up. */
#define SCENE_SUB                                                                                  \
    "{'film':{'width':20,'height':10},"                                                            \
    "'camera':{'eye':[0,1,5],'look_at':[0,1,0],'fov_deg':40},"                                     \
    "'materials':{'grey':{'type':'diffuse'}},"                                                     \
    "'shapes':[{'type':'mesh','file':'../assets/tri.ply','material':'grey'}]}"

#define SCENE_MIN                                                                                  \
    "{'film':{'width':8,'height':6},'camera':{'eye':[0,0,5],'look_at':[0,0,0],'fov_deg':40}}"

/* ------------------------------------------------------------------------------------------
 * Fixture.
 */

/* A copy of s with ' turned into ". Aborts when out of memory (tests only). */
static char *dq(const char *s)
{
    char *t = strdup(s);
    if (!t)
        abort();
    for (char *p = t; *p; p++) {
        if (*p == '\'')
            *p = '"';
    }
    return t;
}

static const char *in_tmp(char *buf, const char *rel)
{
    snprintf(buf, PATH_MAX, "%s/%s", tmp_dir, rel);
    return buf;
}

static bool write_text(const char *path, const char *text, bool quotes)
{
    char *t = quotes ? dq(text) : strdup(text);
    FILE *f = fopen(path, "w");
    bool ok = t && f && fputs(t, f) >= 0;
    if (f)
        ok = fclose(f) == 0 && ok;
    free(t);
    return ok;
}

static bool make_fixture(void)
{
    char templ[] = "/tmp/xs-test-job-XXXXXX";
    char *real = mkdtemp(templ) ? realpath(templ, NULL) : NULL;
    if (!real || strlen(real) > 900) {
        fprintf(stderr, "mkdtemp: %s\n", real ? "path too long" : strerror(errno));
        free(real);
        return false;
    }
    snprintf(tmp_dir, sizeof tmp_dir, "%s", real);
    snprintf(root, sizeof root, "%s/root", real);
    free(real);

    char p[PATH_MAX], q[PATH_MAX];
    bool ok = mkdir(in_tmp(p, "root"), 0755) == 0 && mkdir(in_tmp(p, "root/assets"), 0755) == 0 &&
              mkdir(in_tmp(p, "root/sub"), 0755) == 0 &&
              mkdir(in_tmp(p, "root/dir.json"), 0755) == 0 && mkdir(in_tmp(p, "jobdir"), 0755) == 0;
    ok = ok && write_text(in_tmp(p, "root/assets/tri.ply"), "ply\n", false);
    ok = ok && write_text(in_tmp(p, "root/assets/fog.nvdb"), "stand-in", false);
    ok = ok && write_text(in_tmp(p, "root/balls.json"), SCENE_A, true);
    ok = ok && write_text(in_tmp(p, "root/sub/road.json"), SCENE_SUB, true);
    ok = ok && write_text(in_tmp(p, "root/bad.json"), "{'film': {", true);
    ok = ok && write_text(in_tmp(p, "root/wide.json"),
                          "{'film':{'width':100000,'height':6},"
                          "'camera':{'eye':[0,0,5],'look_at':[0,0,0],'fov_deg':40}}",
                          true);
    ok = ok && write_text(in_tmp(p, "outside.json"), SCENE_MIN, true);
    ok = ok && symlink(in_tmp(q, "outside.json"), in_tmp(p, "root/escape.json")) == 0;
    ok = ok && symlink("balls.json", in_tmp(p, "root/link_in.json")) == 0;
    if (!ok)
        fprintf(stderr, "building the fixture failed: %s\n", strerror(errno));
    return ok;
}

static int remove_entry(const char *path, const struct stat *st, int flag, struct FTW *ftw)
{
    (void)st;
    (void)flag;
    (void)ftw;
    return remove(path);
}

static void remove_fixture(void)
{
    if (tmp_dir[0])
        nftw(tmp_dir, remove_entry, 16, FTW_DEPTH | FTW_PHYS);
}

static bool starts_with(const char *s, const char *prefix)
{
    bool ok = s && strncmp(s, prefix, strlen(prefix)) == 0;
    if (!ok)
        fprintf(stderr, "  \"%.300s\" does not start with \"%s\"\n", s ? s : "(null)", prefix);
    return ok;
}

/* Parses a job written with single quotes. */
static int parse(const char *text, const xs_job_limits_t *lim, const char *scene_root,
                 xs_job_t **job, xs_error_t *err)
{
    char *t = dq(text);
    int rc = xs_job_parse(t, strlen(t), lim, scene_root, job, err);
    free(t);
    return rc;
}

/* xs_job_to_json of a job, or NULL. */
static char *to_json(const xs_job_t *job)
{
    char *s = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_job_to_json(job, &s, &err), 0);
    return s;
}

/* Parses the stored form again and checks it gives the same stored form. */
static void check_round_trip(const xs_job_t *job)
{
    char *first = to_json(job);
    if (!first)
        return;
    xs_job_t *again = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_job_parse(first, strlen(first), NULL, root, &again, &err), 0);
    if (again) {
        char *second = to_json(again);
        XS_CHECK_STR(second, first);
        free(second);
        XS_CHECK(xs_scene_hash(again->scene) == xs_scene_hash(job->scene));
    } else {
        fprintf(stderr, "  round trip failed: %s\n", err.message);
    }
    xs_job_free(again);
    free(first);
}

/* The worker's view: the scene text loaded from another folder, with the root as root. */
static void check_scene_text_loads(const xs_job_t *job)
{
    char *text = xs_job_scene_text(job);
    XS_CHECK(text != NULL);
    if (!text)
        return;
    char jobdir[PATH_MAX];
    in_tmp(jobdir, "jobdir");
    xs_scene_t *s = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(xs_scene_parse(text, strlen(text), jobdir, root, &s, &err), 0);
    if (s) {
        XS_CHECK(xs_scene_hash(s) == xs_scene_hash(job->scene));
        XS_CHECK_INT(s->film.width, job->film.width);
        XS_CHECK_INT(s->film.height, job->film.height);
        XS_CHECK(s->film.seed == job->film.seed);
    } else {
        fprintf(stderr, "  scene text did not load: %s\n", err.message);
    }
    xs_scene_free(s);
    free(text);
}

/* ------------------------------------------------------------------------------------------
 * Valid jobs.
 */

static void test_inline_defaults(void)
{
    xs_job_t *job = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(parse("{'scene':" SCENE_A "}", NULL, root, &job, &err), 0);
    XS_CHECK(job != NULL);
    if (!job) {
        fprintf(stderr, "  %s\n", err.message);
        return;
    }
    XS_CHECK_STR(job->name, "job");
    XS_CHECK_INT(job->render.mode, XS_MODE_XS);
    XS_CHECK_INT(job->render.max_spp, 16);
    XS_CHECK_INT(job->render.min_spp, 1);
    XS_CHECK_NEAR(job->render.weights[0], 0.5, 0);
    XS_CHECK_NEAR(job->render.weights[1], 0.5, 0);
    XS_CHECK_INT(job->render.op, XS_OP_ADD);
    XS_CHECK_INT(job->priority, 0);
    XS_CHECK_INT(job->film.width, 64);
    XS_CHECK_INT(job->film.height, 48);
    XS_CHECK(job->film.seed == 3);
    XS_CHECK(!job->film_width_set && !job->film_height_set && !job->film_seed_set);
    XS_CHECK(job->scene_path == NULL && job->scene_file == NULL);
    XS_CHECK(job->scene != NULL);

    /* scene_json: as submitted (relative paths kept), keys sorted, no whitespace. */
    XS_CHECK(starts_with(job->scene_json, "{\"camera\":{\"eye\":[0,1,5],\"fov_deg\":40,"
                                          "\"look_at\":[0,1,0]},\"film\":"));
    XS_CHECK_CONTAINS(job->scene_json, "\"file\":\"assets/tri.ply\"");
    XS_CHECK_CONTAINS(job->scene_json, "\"materials\":{\"grey\":{\"type\":\"diffuse\"},\"red\":");

    /* The scene text names its assets by absolute paths inside the root. */
    char *text = xs_job_scene_text(job);
    char want[PATH_MAX + 32];
    snprintf(want, sizeof want, "\"file\":\"%s/assets/tri.ply\"", root);
    XS_CHECK_CONTAINS(text, want);
    snprintf(want, sizeof want, "\"file\":\"%s/assets/fog.nvdb\"", root);
    XS_CHECK_CONTAINS(text, want);
    XS_CHECK_CONTAINS(text, "\"film\":{\"height\":48,\"seed\":3,\"width\":64}");
    free(text);
    check_scene_text_loads(job);

    char *stored = to_json(job);
    XS_CHECK(starts_with(stored,
                         "{\"film\":{\"height\":48,\"seed\":3,\"width\":64},\"name\":"
                         "\"job\",\"priority\":0,\"render\":{\"max_spp\":16,\"min_spp\":1,"
                         "\"mode\":\"xs\",\"op\":\"add\",\"weights\":[0.5,0.5]},\"scene\":"));
    /* The stored scene is scene_json itself. */
    if (stored && job->scene_json) {
        const char *scene = strstr(stored, "\"scene\":") + 8;
        XS_CHECK(strncmp(scene, job->scene_json, strlen(job->scene_json)) == 0);
        XS_CHECK_STR(scene + strlen(job->scene_json), "}");
    }
    free(stored);
    check_round_trip(job);
    xs_job_free(job);
}

static void test_scene_path_job(void)
{
    xs_job_t *job = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(parse("{'name':'my job','scene_path':'balls.json','priority':-5,"
                       "'render':{'mode':'gold','max_spp':64,'_note':'x'},'film':{'width':32},"
                       "'_comment':'notes are allowed'}",
                       NULL, root, &job, &err),
                 0);
    XS_CHECK(job != NULL);
    if (!job) {
        fprintf(stderr, "  %s\n", err.message);
        return;
    }
    char want[PATH_MAX + 64];
    XS_CHECK_STR(job->name, "my job");
    XS_CHECK_STR(job->scene_path, "balls.json");
    snprintf(want, sizeof want, "%s/balls.json", root);
    XS_CHECK_STR(job->scene_file, want);
    XS_CHECK(job->scene_json == NULL);
    XS_CHECK_INT(job->render.mode, XS_MODE_GOLD);
    XS_CHECK_INT(job->render.max_spp, 64);
    XS_CHECK_INT(job->priority, -5);
    XS_CHECK(job->film_width_set && !job->film_height_set);
    XS_CHECK_INT(job->film.width, 32);
    XS_CHECK_INT(job->film.height, 48);
    XS_CHECK_INT(job->scene->film.width, 32);

    char *stored = to_json(job);
    XS_CHECK_STR(stored,
                 "{\"film\":{\"height\":48,\"seed\":3,\"width\":32},\"name\":\"my job\","
                 "\"priority\":-5,\"render\":{\"max_spp\":64,\"min_spp\":1,\"mode\":\"gold\","
                 "\"op\":\"add\",\"weights\":[0.5,0.5]},\"scene_path\":\"balls.json\"}");
    free(stored);
    char *text = xs_job_scene_text(job);
    XS_CHECK_CONTAINS(text, "\"film\":{\"height\":48,\"seed\":3,\"width\":32}");
    snprintf(want, sizeof want, "\"file\":\"%s/assets/tri.ply\"", root);
    XS_CHECK_CONTAINS(text, want);
    free(text);
    check_scene_text_loads(job);
    check_round_trip(job);
    xs_job_free(job);

    /* A scene in a subfolder: default name from the file, assets found through "..", every
     * override applied, and the worker's copy needs no relative path. */
    job = NULL;
    XS_CHECK_INT(parse("{'scene_path':'sub/road.json','film':{'width':16,'height':9,'seed':77},"
                       "'render':{'mode':'xs-adaptive','max_spp':256,'min_spp':0,"
                       "'weights':[0.25,2],'op':'mul'}}",
                       NULL, root, &job, &err),
                 0);
    XS_CHECK(job != NULL);
    if (job) {
        XS_CHECK_STR(job->name, "road");
        XS_CHECK_INT(job->render.mode, XS_MODE_XS_ADAPTIVE);
        XS_CHECK_INT(job->render.min_spp, 0);
        XS_CHECK_INT(job->render.op, XS_OP_MUL);
        XS_CHECK_NEAR(job->render.weights[1], 2, 0);
        XS_CHECK(job->film.width == 16 && job->film.height == 9 && job->film.seed == 77);
        char *t = xs_job_scene_text(job);
        XS_CHECK_CONTAINS(t, "\"film\":{\"height\":9,\"seed\":77,\"width\":16}");
        XS_CHECK(t && !strstr(t, "../"));
        free(t);
        check_scene_text_loads(job);
        check_round_trip(job);
        char *s = to_json(job);
        XS_CHECK_CONTAINS(s, "\"render\":{\"max_spp\":256,\"min_spp\":0,\"mode\":\"xs-adaptive\","
                             "\"op\":\"mul\",\"weights\":[0.25,2]}");
        free(s);
    }
    xs_job_free(job);

    /* A symlink that stays inside the root is fine and resolves to its target. */
    job = NULL;
    XS_CHECK_INT(parse("{'scene_path':'link_in.json'}", NULL, root, &job, &err), 0);
    if (job) {
        snprintf(want, sizeof want, "%s/balls.json", root);
        XS_CHECK_STR(job->scene_file, want);
        XS_CHECK_STR(job->name, "link_in");
    }
    xs_job_free(job);
}

/* Formatting and key order do not change what is stored. */
static void test_canonical(void)
{
    xs_job_t *a = NULL, *b = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(parse("{'scene':" SCENE_MIN ",'priority':3,'render':{'op':'add','mode':'x'}}",
                       NULL, root, &a, &err),
                 0);
    XS_CHECK_INT(parse("\n{ 'render' : { 'mode' : 'x' } , 'priority' : 3.0 ,\n 'scene' : {'camera':"
                       "{'fov_deg':40,'look_at':[0,0,0],'eye':[0,0,5.0]},'film':{'height':6,"
                       "'width':8}} }",
                       NULL, root, &b, &err),
                 0);
    if (a && b) {
        XS_CHECK_STR(a->scene_json, b->scene_json);
        XS_CHECK_STR(a->scene_json,
                     "{\"camera\":{\"eye\":[0,0,5],\"fov_deg\":40,\"look_at\":[0,0,0]"
                     "},\"film\":{\"height\":6,\"width\":8}}");
        char *ja = to_json(a), *jb = to_json(b);
        XS_CHECK_STR(ja, jb);
        free(ja);
        free(jb);
    }
    xs_job_free(a);
    xs_job_free(b);

    /* An override can repair the scene's own film; a scene without film gets one. */
    xs_job_t *c = NULL;
    XS_CHECK_INT(parse("{'scene':{'film':{'width':0,'height':6},'camera':{'eye':[0,0,5],"
                       "'look_at':[0,0,0],'fov_deg':40}},'film':{'width':640}}",
                       NULL, root, &c, &err),
                 0);
    XS_CHECK(c && c->film.width == 640);
    xs_job_free(c);
    c = NULL;
    XS_CHECK_INT(parse("{'scene':{'camera':{'eye':[0,0,5],'look_at':[0,0,0],'fov_deg':40}},"
                       "'film':{'width':10,'height':20}}",
                       NULL, NULL, &c, &err),
                 0);
    if (c) {
        XS_CHECK(c->film.width == 10 && c->film.height == 20 && c->film.seed == 0);
        char *t = xs_job_scene_text(c);
        XS_CHECK_STR(t, "{\"camera\":{\"eye\":[0,0,5],\"fov_deg\":40,\"look_at\":[0,0,0]},"
                        "\"film\":{\"height\":20,\"width\":10}}");
        free(t);
    }
    xs_job_free(c);
}

/* ------------------------------------------------------------------------------------------
 * Bad jobs.
 */

typedef struct bad_case {
    const char *json; /* single quotes */
    int code;
    int status;
    const char *field;
    const char *message; /* a substring of the message */
} bad_case_t;

static const bad_case_t bad_cases[] = {
    /* Not JSON, or not a job object. */
    {"{", XS_EBAD_JSON, 400, "", "invalid JSON at line 1, column 2 (unexpected end of text)"},
    {"", XS_EBAD_JSON, 400, "", "invalid JSON at line 1, column 1"},
    {"{'scene_path':'balls.json',}", XS_EBAD_JSON, 400, "", "invalid JSON at line 1, column"},
    {"{'scene_path':'balls.json'} x", XS_EBAD_JSON, 400, "", "invalid JSON"},
    {"{'render':{'max_spp':NaN},'scene_path':'balls.json'}", XS_EBAD_JSON, 400, "", "invalid JSON"},
    {"[]", XS_EINVALID_FIELD, 400, "", "the job must be a JSON object, got an array"},
    {"{'scene_path':'balls.json\\u0000.png'}", XS_EBAD_JSON, 400, "", "\\u0000 in a string"},
    /* Unknown and repeated keys. */
    {"{'scene_path':'balls.json','colour':1}", XS_EUNKNOWN_FIELD, 400, "colour",
     "colour: unknown field (expected one of: name, scene, scene_path, render, film, priority)"},
    {"{'scene_path':'balls.json','render':{'fast':true}}", XS_EUNKNOWN_FIELD, 400, "render.fast",
     "unknown field"},
    {"{'scene_path':'balls.json','film':{'depth':1}}", XS_EUNKNOWN_FIELD, 400, "film.depth",
     "expected one of: width, height, seed"},
    {"{'scene_path':'balls.json','priority':1,'priority':2}", XS_EINVALID_FIELD, 400, "priority",
     "is given more than once"},
    /* Wrong types. */
    {"{'scene_path':5}", XS_EINVALID_FIELD, 400, "scene_path", "must be a string, got 5"},
    {"{'scene':5}", XS_EINVALID_FIELD, 400, "scene", "scene: must be an object, got 5"},
    {"{'scene':[]}", XS_EINVALID_FIELD, 400, "scene", "must be an object, got an array"},
    {"{'scene_path':'balls.json','render':'fast'}", XS_EINVALID_FIELD, 400, "render",
     "render: must be an object, got a string"},
    {"{'scene_path':'balls.json','render':{'max_spp':'16'}}", XS_EINVALID_FIELD, 400,
     "render.max_spp", "render.max_spp: must be an integer in 1..65535, got a string"},
    {"{'scene_path':'balls.json','render':{'max_spp':16.5}}", XS_EINVALID_FIELD, 400,
     "render.max_spp", "got 16.5"},
    {"{'scene_path':'balls.json','render':{'mode':3}}", XS_EINVALID_FIELD, 400, "render.mode",
     "must be a string, got 3"},
    {"{'scene_path':'balls.json','render':{'weights':'x'}}", XS_EINVALID_FIELD, 400,
     "render.weights", "must be an array of 2 numbers, got a string"},
    {"{'scene_path':'balls.json','render':{'weights':[1]}}", XS_EINVALID_FIELD, 400,
     "render.weights", "must be an array of 2 numbers, got 1 elements"},
    {"{'scene_path':'balls.json','render':{'weights':[1,-1]}}", XS_EINVALID_FIELD, 400,
     "render.weights[1]", "render.weights[1]: must be finite and >= 0, got -1"},
    {"{'scene_path':'balls.json','render':{'weights':[1,null]}}", XS_EINVALID_FIELD, 400,
     "render.weights[1]", "got null"},
    {"{'scene_path':'balls.json','priority':true}", XS_EINVALID_FIELD, 400, "priority",
     "priority: must be an integer in -1000..1000, got a boolean"},
    {"{'scene_path':'balls.json','name':7}", XS_EINVALID_FIELD, 400, "name",
     "must be a string, got 7"},
    {"{'scene_path':'balls.json','film':[]}", XS_EINVALID_FIELD, 400, "film",
     "must be an object, got an array"},
    {"{'scene_path':'balls.json','film':{'width':'64'}}", XS_EINVALID_FIELD, 400, "film.width",
     "got a string"},
    /* Numbers that are not finite (1e999 parses as infinity). */
    {"{'scene_path':'balls.json','render':{'max_spp':1e999}}", XS_EINVALID_FIELD, 400,
     "render.max_spp", "got inf"},
    {"{'scene_path':'balls.json','render':{'weights':[1e999,0]}}", XS_EINVALID_FIELD, 400,
     "render.weights[0]", "render.weights[0]: must be finite and >= 0, got inf"},
    {"{'scene_path':'balls.json','film':{'width':-1e999}}", XS_EINVALID_FIELD, 400, "film.width",
     "got -inf"},
    {"{'scene_path':'balls.json','film':{'seed':1e999}}", XS_EINVALID_FIELD, 400, "film.seed",
     "got inf"},
    {"{'scene_path':'balls.json','priority':1e999}", XS_EINVALID_FIELD, 400, "priority", "got inf"},
    /* Values out of range. */
    {"{'scene_path':'balls.json','render':{'mode':'fast'}}", XS_EINVALID_FIELD, 400, "render.mode",
     "render.mode: unknown mode \"fast\" (expected gold, xs, x, s, xs-adaptive)"},
    {"{'scene_path':'balls.json','render':{'op':'sub'}}", XS_EINVALID_FIELD, 400, "render.op",
     "render.op: unknown op \"sub\" (expected add, mul)"},
    {"{'scene_path':'balls.json','film':{'width':0}}", XS_EINVALID_FIELD, 400, "film.width",
     "film.width: must be an integer in 1..16384, got 0"},
    {"{'scene_path':'balls.json','film':{'width':100000}}", XS_ETOO_LARGE, 413, "film.width",
     "film.width: must be an integer in 1..16384, got 100000"},
    {"{'scene_path':'balls.json','film':{'height':16385}}", XS_ETOO_LARGE, 413, "film.height",
     "must be an integer in 1..16384, got 16385"},
    {"{'scene_path':'balls.json','film':{'seed':-1}}", XS_EINVALID_FIELD, 400, "film.seed",
     "must be an integer in 0..9007199254740991, got -1"},
    {"{'scene_path':'balls.json','render':{'max_spp':0}}", XS_EINVALID_FIELD, 400, "render.max_spp",
     "must be an integer in 1..65535, got 0"},
    {"{'scene_path':'balls.json','render':{'max_spp':65536}}", XS_ETOO_LARGE, 413, "render.max_spp",
     "must be an integer in 1..65535, got 65536"},
    {"{'scene_path':'balls.json','render':{'min_spp':17}}", XS_EINVALID_FIELD, 400,
     "render.min_spp", "render.min_spp: must be an integer in 0..16 (at most max_spp), got 17"},
    {"{'scene_path':'balls.json','render':{'min_spp':-1,'max_spp':4}}", XS_EINVALID_FIELD, 400,
     "render.min_spp", "must be an integer in 0..4 (at most max_spp), got -1"},
    {"{'scene_path':'balls.json','priority':1001}", XS_EINVALID_FIELD, 400, "priority",
     "priority: must be an integer in -1000..1000, got 1001"},
    {"{'scene_path':'balls.json','name':''}", XS_EINVALID_FIELD, 400, "name",
     "must be 1..128 bytes long, got 0"},
    {"{'scene_path':'balls.json','name':'a\\nb'}", XS_EINVALID_FIELD, 400, "name",
     "must be valid UTF-8 without control characters"},
    {"{'scene_path':'balls.json','name':'\xff'}", XS_EINVALID_FIELD, 400, "name",
     "must be valid UTF-8"},
    {"{'scene_path':'balls.json','name':'0123456789012345678901234567890123456789012345678901234"
     "567890123456789012345678901234567890123456789012345678901234567890123456789'}",
     XS_EINVALID_FIELD, 400, "name", "must be 1..128 bytes long, got 130"},
    /* Scene sources. */
    {"{'scene':" SCENE_MIN ",'scene_path':'balls.json'}", XS_EINVALID_FIELD, 400, "scene",
     "scene: exactly one of scene and scene_path must be given"},
    {"{'name':'x'}", XS_EMISSING_FIELD, 400, "scene",
     "scene: exactly one of scene and scene_path must be given"},
    {"{'scene_path':'../outside.json'}", XS_EBAD_PATH, 400, "scene_path",
     "scene_path: must not have a \"..\" component, got \"../outside.json\""},
    {"{'scene_path':'sub/../balls.json'}", XS_EBAD_PATH, 400, "scene_path",
     "must not have a \"..\" component"},
    {"{'scene_path':'sub/..'}", XS_EBAD_PATH, 400, "scene_path", "\"..\" component"},
    {"{'scene_path':'/etc/passwd'}", XS_EBAD_PATH, 400, "scene_path",
     "must be relative to the scene root, got an absolute path"},
    {"{'scene_path':''}", XS_EINVALID_FIELD, 400, "scene_path", "must be a non-empty path"},
    {"{'scene_path':'escape.json'}", XS_EBAD_PATH, 400, "scene_path", "leaves the scene root"},
    {"{'scene_path':'nope.json'}", XS_EBAD_FILE, 400, "scene_path", "No such file or directory"},
    {"{'scene_path':'dir.json'}", XS_EBAD_FILE, 400, "scene_path", "not a regular file"},
    {"{'scene_path':'bad.json'}", XS_EBAD_JSON, 400, "scene_path",
     "scene_path: bad.json: invalid JSON at line 1, column 11 (unexpected end of text)"},
    {"{'scene_path':'wide.json'}", XS_ETOO_LARGE, 413, "scene_path",
     "scene_path: wide.json: film.width: must be an integer in 1..16384, got 100000"},
    /* Errors inside an inline scene name their place in the job. */
    {"{'scene':{'film':{'width':0,'height':6},'camera':{'eye':[0,0,5],'look_at':[0,0,0],"
     "'fov_deg':40}}}",
     XS_EINVALID_FIELD, 400, "scene.film.width",
     "scene.film.width: must be an integer in 1..16384, got 0"},
    {"{'scene':{'film':{'width':8,'height':6}}}", XS_EMISSING_FIELD, 400, "scene.camera",
     "scene.camera: is required"},
    {"{'scene':{'film':{'width':8,'height':6},'camera':{'eye':[0,0,5],'look_at':[0,0,0],"
     "'fov_deg':40},'materials':{'m':{'type':'diffuse'}},'shapes':[{'type':'mesh',"
     "'file':'../outside.json','material':'m'}]}}",
     XS_EBAD_PATH, 400, "scene.shapes[0].file", "leaves the scene root"},
    {"{'scene':{'film':{'width':8,'height':6},'camera':{'eye':[0,0,5],'look_at':[0,0,0],"
     "'fov_deg':1e999}}}",
     XS_EINVALID_FIELD, 400, "scene.camera.fov_deg", "got inf"},
    {"{'scene':{'film':{'width':8,'height':6},'camera':{'eye':[0,0,5],'look_at':[0,0,0],"
     "'fov_deg':40},'fog':1}}",
     XS_EUNKNOWN_FIELD, 400, "scene.fog", "unknown field"},
};

static void check_bad(const char *json, size_t len, const xs_job_limits_t *lim,
                      const char *scene_root, int code, int status, const char *field,
                      const char *message)
{
    xs_job_t *job = NULL;
    xs_error_t err = {0};
    int rc = xs_job_parse(json, len, lim, scene_root, &job, &err);
    XS_CHECK_INT(rc, code);
    XS_CHECK(job == NULL);
    XS_CHECK_INT(err.code, code);
    XS_CHECK_INT(xs_err_http_status(err.code), status);
    XS_CHECK_STR(err.field, field);
    XS_CHECK_CONTAINS(err.message, message);
    if (rc != code || strcmp(err.field, field) || !strstr(err.message, message))
        fprintf(stderr, "  (job %.120s -> %d \"%s\" \"%s\")\n", json, rc, err.field, err.message);
    xs_job_free(job);
}

static void test_bad_jobs(void)
{
    for (size_t i = 0; i < sizeof bad_cases / sizeof bad_cases[0]; i++) {
        const bad_case_t *b = &bad_cases[i];
        char *t = dq(b->json);
        check_bad(t, strlen(t), NULL, root, b->code, b->status, b->field, b->message);
        free(t);
    }

    /* The three messages the API documents, exactly. */
    xs_job_t *job = NULL;
    xs_error_t err = {0};
    XS_CHECK_INT(
        parse("{'scene_path':'balls.json','render':{'mode':'fast'}}", NULL, root, &job, &err),
        XS_EINVALID_FIELD);
    XS_CHECK_STR(err.message,
                 "render.mode: unknown mode \"fast\" (expected gold, xs, x, s, xs-adaptive)");
    xs_error_clear(&err);
    XS_CHECK_INT(parse("{'scene_path':'balls.json','film':{'width':0}}", NULL, root, &job, &err),
                 XS_EINVALID_FIELD);
    XS_CHECK_STR(err.message, "film.width: must be an integer in 1..16384, got 0");
    xs_error_clear(&err);
    XS_CHECK_INT(parse("{}", NULL, root, &job, &err), XS_EMISSING_FIELD);
    XS_CHECK_STR(err.message, "scene: exactly one of scene and scene_path must be given");
    XS_CHECK_STR(err.field, "scene");
    XS_CHECK(job == NULL);

    /* A NUL byte in the text, and nesting past 64 levels, are refused before cJSON. */
    const char nul[] = "{\"scene_path\":\"balls.json\"}\0";
    check_bad(nul, sizeof nul - 1, NULL, root, XS_EBAD_JSON, 400, "", "NUL byte");
    char deep[400];
    size_t n = (size_t)snprintf(deep, sizeof deep, "{\"scene_path\":\"balls.json\",\"_x\":");
    for (int i = 0; i < 64; i++)
        deep[n++] = '[';
    for (int i = 0; i < 64; i++)
        deep[n++] = ']';
    deep[n++] = '}';
    check_bad(deep, n, NULL, root, XS_ETOO_LARGE, 413, "", "nested deeper than 64 levels");
    /* 63 levels inside the job's own object are fine. */
    n = (size_t)snprintf(deep, sizeof deep, "{\"scene_path\":\"balls.json\",\"_x\":");
    for (int i = 0; i < 63; i++)
        deep[n++] = '[';
    for (int i = 0; i < 63; i++)
        deep[n++] = ']';
    deep[n++] = '}';
    XS_CHECK_INT(xs_job_parse(deep, n, NULL, root, &job, &err), 0);
    xs_job_free(job);
    job = NULL;

    /* Configured limits. */
    xs_job_limits_t lim = {.max_dim = 1024, .max_spp = 256, .max_json_bytes = 200};
    char *t = dq("{'scene_path':'balls.json','film':{'width':2048}}");
    check_bad(t, strlen(t), &lim, root, XS_ETOO_LARGE, 413, "film.width",
              "film.width: must be an integer in 1..1024, got 2048");
    free(t);
    t = dq("{'scene_path':'balls.json','render':{'max_spp':512}}");
    check_bad(t, strlen(t), &lim, root, XS_ETOO_LARGE, 413, "render.max_spp",
              "must be an integer in 1..256, got 512");
    free(t);
    /* balls.json itself is bigger than 200 bytes. */
    t = dq("{'scene_path':'balls.json'}");
    check_bad(t, strlen(t), &lim, root, XS_ETOO_LARGE, 413, "scene_path",
              "scene files are limited to 200 bytes");
    free(t);
    lim.max_json_bytes = 10;
    t = dq("{'scene_path':'balls.json'}");
    check_bad(t, strlen(t), &lim, root, XS_ETOO_LARGE, 413, "", "the limit is 10");
    free(t);

    /* Without a scene root there is no scene_path, and inline scenes may name no file. */
    t = dq("{'scene_path':'balls.json'}");
    check_bad(t, strlen(t), NULL, NULL, XS_EBAD_PATH, 400, "scene_path", "no scene root");
    free(t);
    t = dq("{'scene':" SCENE_A "}");
    check_bad(t, strlen(t), NULL, NULL, XS_EBAD_PATH, 400, "scene.shapes[1].file", "");
    free(t);
    check_bad(NULL, 0, NULL, root, XS_EBAD_JSON, 400, "", "no JSON text");
}

int main(void)
{
    if (!make_fixture()) {
        remove_fixture();
        return 1;
    }
    XS_RUN(test_inline_defaults);
    XS_RUN(test_scene_path_job);
    XS_RUN(test_canonical);
    XS_RUN(test_bad_jobs);
    remove_fixture();
    return xs_test_finish();
}
