/*
 * Unit tests for proto/batch.c and proto/jsonpath.c: expansion of sweeps (explicit values,
 * linear and log ranges, several side by side) and camera paths (the interpolated values,
 * exact ends), scene_path bases (put inline only when the scene changes), names of frames,
 * the job limit, and errors that name the element of the batch document that is wrong.
 * JSON here is written with single quotes, which dq() turns into double quotes.
 */
#include <cjson/cJSON.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "proto/batch.h"
#include "proto/error.h"
#include "proto/jsonpath.h"
#include "tests/unit/xs_test.h"

static char root[512];

#define SCENE                                                                                      \
    "{'film':{'width':8,'height':6,'seed':1},"                                                     \
    "'camera':{'eye':[0,1,5],'look_at':[0,1,0],'fov_deg':40},"                                     \
    "'materials':{'grey':{'type':'diffuse'}},"                                                     \
    "'shapes':[{'type':'sphere','center':[0,1,0],'radius':1,'material':'grey'}],"                  \
    "'lights':[{'type':'point','position':[0,4,0],'intensity':[50,50,50]}],"                       \
    "'media':[{'sigma_a':[0.01,0.01,0.01],'sigma_s':[0.1,0.1,0.1],"                                \
    "'density':{'type':'constant','value':1}}]}"

static char *dq(const char *s)
{
    char *t = strdup(s);
    if (!t)
        abort();
    for (char *p = t; *p; p++)
        if (*p == '\'')
            *p = '"';
    return t;
}

/* Parses a batch given with single quotes. */
static int parse(const char *text, int max_jobs, xs_batch_t **b, xs_error_t *err)
{
    char *j = dq(text);
    xs_batch_limits_t bl = {max_jobs, 0};
    memset(err, 0, sizeof *err);
    int rc = xs_batch_parse(j, strlen(j), &bl, NULL, root, b, err);
    free(j);
    return rc;
}

/* Parses a batch that must be good: 1 with *b set, or 0 after a failed check that prints the
 * parser's message. */
static int parse_ok(const char *text, int max_jobs, xs_batch_t **b)
{
    xs_error_t err;
    int rc = parse(text, max_jobs, b, &err);
    XS_CHECK_INT(rc, 0);
    if (rc)
        fprintf(stderr, "batch refused: %s\n", err.message);
    return rc == 0;
}

/* A number at path in the i-th expanded job. */
static double num_at(const xs_batch_t *b, size_t i, const char *path)
{
    cJSON *doc = cJSON_Parse(b->jobs[i].job_json);
    const cJSON *v = xs_jsonpath_get(doc, path);
    double d = cJSON_IsNumber(v) ? v->valuedouble : NAN;
    cJSON_Delete(doc);
    return d;
}

static void test_jsonpath(void)
{
    cJSON *doc = cJSON_Parse("{\"a\":{\"b\":[1,{\"c\":2}]}}");
    xs_error_t err = {0};
    cJSON *v = cJSON_CreateNumber(7);
    XS_CHECK_INT(xs_jsonpath_set(doc, "a.b[1].c", v, "f", &err), 0);
    XS_CHECK_INT(((const cJSON *)xs_jsonpath_get(doc, "a.b[1].c"))->valuedouble, 7);
    XS_CHECK_INT(xs_jsonpath_set(doc, "a.new.deep", v, "f", &err), 0);
    XS_CHECK(xs_jsonpath_get(doc, "a.new.deep") != NULL);
    memset(&err, 0, sizeof err);
    XS_CHECK_INT(xs_jsonpath_set(doc, "a.b[5]", v, "f", &err), XS_EINVALID_FIELD);
    XS_CHECK_CONTAINS(err.message, "a.b[5] does not exist (the array has 2 elements)");
    memset(&err, 0, sizeof err);
    XS_CHECK_INT(xs_jsonpath_set(doc, "a.b.c", v, "f", &err), XS_EINVALID_FIELD);
    memset(&err, 0, sizeof err);
    XS_CHECK_INT(xs_jsonpath_check("a..b", "f", &err), XS_EINVALID_FIELD);
    XS_CHECK_STR(err.field, "f");
    memset(&err, 0, sizeof err);
    XS_CHECK_INT(xs_jsonpath_check("[0]", "f", &err), XS_EINVALID_FIELD);
    XS_CHECK_INT(xs_jsonpath_check("a[0][1].b_c-d", "f", NULL), 0);
    XS_CHECK(xs_jsonpath_covers("a.b", "a.b"));
    XS_CHECK(xs_jsonpath_covers("a.b", "a.b[1]"));
    XS_CHECK(xs_jsonpath_covers("a", "a.b.c"));
    XS_CHECK(!xs_jsonpath_covers("a.b", "a.bc"));
    XS_CHECK(xs_jsonpath_get(doc, "a.x") == NULL);
    cJSON_Delete(v);
    cJSON_Delete(doc);
}

static void test_camera_path(void)
{
    xs_batch_t *b = NULL;
    if (!parse_ok("{'name':'fly','base':{'scene':" SCENE ",'render':{'mode':'gold'}},"
                  "'camera_path':{'frames':5,'from':{'eye':[0,1,5],'fov_deg':30},"
                  "'to':{'eye':[2,1,5],'fov_deg':50}}}",
                  0, &b))
        return;
    XS_CHECK_INT(b->n, 5);
    XS_CHECK_STR(b->name, "fly");
    for (size_t k = 0; k < b->n; k++) {
        /* Dyadic steps: exact. */
        XS_CHECK(num_at(b, k, "scene.camera.eye[0]") == 0.5 * (double)k);
        XS_CHECK(num_at(b, k, "scene.camera.eye[2]") == 5);
        XS_CHECK(num_at(b, k, "scene.camera.fov_deg") == 30 + 5 * (double)k);
        XS_CHECK(num_at(b, k, "scene.camera.look_at[1]") == 1);
        XS_CHECK_INT(b->jobs[k].frame, (long long)k);
        XS_CHECK_INT(b->jobs[k].job->render.mode, XS_MODE_GOLD);
        XS_CHECK(b->jobs[k].job->scene->camera.eye.x == 0.5 * (double)k);
    }
    XS_CHECK_STR(b->jobs[0].job->name, "fly-0000");
    XS_CHECK_STR(b->jobs[4].job->name, "fly-0004");
    xs_batch_free(b);

    /* Non-dyadic ends: the formula (1-t)*from + t*to, the last frame exactly `to`. */
    if (!parse_ok("{'base':{'scene':" SCENE "},'camera_path':{'frames':4,"
                  "'from':{'eye':[0.1,1,5]},'to':{'eye':[0.7,1,5]}}}",
                  0, &b))
        return;
    for (int k = 0; k < 4; k++) {
        double t = k / 3.0;
        double want = k == 3 ? 0.7 : (1 - t) * 0.1 + t * 0.7;
        /* Stored jobs hold numbers as cJSON prints them (15 digits when that reads back
         * within an ulp), so the value a frame renders is the printed one. */
        cJSON *n = cJSON_CreateNumber(want);
        char *s = cJSON_PrintUnformatted(n);
        want = atof(s);
        free(s);
        cJSON_Delete(n);
        XS_CHECK(num_at(b, (size_t)k, "scene.camera.eye[0]") == want);
    }
    XS_CHECK(num_at(b, 3, "scene.camera.eye[0]") == 0.7);
    XS_CHECK_STR(b->name, "job");
    xs_batch_free(b);
}

static void test_sweeps(void)
{
    xs_batch_t *b = NULL;
    if (!parse_ok("{'base':{'name':'fog','scene':" SCENE "},"
                  "'sweep':{'field':'scene.media[0].density.value','values':[0.5,1,2]}}",
                  0, &b))
        return;
    XS_CHECK_INT(b->n, 3);
    XS_CHECK(num_at(b, 0, "scene.media[0].density.value") == 0.5);
    XS_CHECK(num_at(b, 2, "scene.media[0].density.value") == 2);
    XS_CHECK(b->jobs[1].job->scene->media[0].density.value == 1);
    XS_CHECK_STR(b->jobs[2].job->name, "fog-0002");
    XS_CHECK_STR(b->name, "fog");
    xs_batch_free(b);

    /* A log range and a linear one side by side, on a job field too. */
    if (!parse_ok("{'base':{'scene':" SCENE "},'sweep':["
                  "{'field':'scene.media[0].density.value','from':0.01,'to':1,'steps':3,"
                  "'spacing':'log'},"
                  "{'field':'scene.media[0].sigma_s','from':[0,0.2,0.4],'to':[1,1,1],'steps':3},"
                  "{'field':'render.max_spp','values':[1,2,4]}]}",
                  0, &b))
        return;
    XS_CHECK_INT(b->n, 3);
    XS_CHECK(num_at(b, 0, "scene.media[0].density.value") == 0.01);
    XS_CHECK_NEAR(num_at(b, 1, "scene.media[0].density.value"), 0.1, 1e-12);
    XS_CHECK(num_at(b, 2, "scene.media[0].density.value") == 1);
    XS_CHECK(num_at(b, 1, "scene.media[0].sigma_s[0]") == 0.5);
    XS_CHECK(num_at(b, 1, "scene.media[0].sigma_s[1]") == 0.6);
    XS_CHECK(num_at(b, 2, "scene.media[0].sigma_s[2]") == 1);
    XS_CHECK_INT(b->jobs[0].job->render.max_spp, 1);
    XS_CHECK_INT(b->jobs[2].job->render.max_spp, 4);
    xs_batch_free(b);
}

static void write_file(const char *name, const char *text)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", root, name);
    FILE *f = fopen(path, "w");
    char *t = dq(text);
    fputs(t, f);
    fclose(f);
    free(t);
}

static void test_scene_path(void)
{
    write_file("s.json", SCENE);
    xs_batch_t *b = NULL;
    if (!parse_ok("{'base':{'scene_path':'s.json','film':{'width':4}},"
                  "'sweep':{'field':'scene.camera.fov_deg','values':[30,60]}}",
                  0, &b))
        return;
    XS_CHECK_INT(b->n, 2);
    XS_CHECK(b->jobs[0].job->scene_path == NULL); /* inline now */
    XS_CHECK(num_at(b, 1, "scene.camera.fov_deg") == 60);
    XS_CHECK_INT(b->jobs[1].job->film.width, 4);
    XS_CHECK_STR(b->jobs[1].job->name, "s-0001");
    xs_batch_free(b);

    /* A sweep of a job field keeps the scene_path. */
    if (!parse_ok("{'jobs':[{'scene_path':'s.json'},{'base':{'scene_path':'s.json'},"
                  "'sweep':{'field':'film.seed','from':1,'to':3,'steps':3}}]}",
                  0, &b))
        return;
    XS_CHECK_INT(b->n, 4);
    XS_CHECK_STR(b->name, "batch");
    XS_CHECK_STR(b->jobs[0].job->scene_path, "s.json");
    XS_CHECK_INT(b->jobs[0].frame, -1);
    XS_CHECK_STR(b->jobs[3].job->scene_path, "s.json");
    XS_CHECK_INT(b->jobs[3].job->film.seed, 3);
    XS_CHECK_INT(b->jobs[2].job->film.seed, 2);
    XS_CHECK_INT(b->jobs[3].element, 1);
    xs_batch_free(b);
}

/* Expects an error with this code and field, the message containing needle. */
static void expect_error(const char *text, int max_jobs, int code, const char *field,
                         const char *needle)
{
    xs_batch_t *b = NULL;
    xs_error_t err;
    int rc = parse(text, max_jobs, &b, &err);
    XS_CHECK_INT(rc, code);
    XS_CHECK(b == NULL);
    XS_CHECK_STR(err.field, field);
    XS_CHECK_CONTAINS(err.message, needle);
    xs_batch_free(b);
}

static void test_errors(void)
{
    const char *J = "{'scene':" SCENE "}";
    char text[8192];
    snprintf(text, sizeof text, "{'jobs':[%s,%s,%s,{'scene':" SCENE ",'film':{'width':0}}]}", J, J,
             J);
    expect_error(text, 0, XS_EINVALID_FIELD, "jobs[3].film.width", "jobs[3].film.width: must be");
    expect_error("{'scene':" SCENE ",'film':{'width':0}}", 0, XS_EINVALID_FIELD, "film.width",
                 "must be an integer");
    snprintf(text, sizeof text,
             "{'jobs':[%s,{'base':%s,'sweep':{'field':'scene.media[0].density.value',"
             "'values':[1,2,-1]}}]}",
             J, J);
    expect_error(text, 0, XS_EINVALID_FIELD, "jobs[1].sweep.values[2]",
                 "frame 2: scene.media[0].density.value");
    expect_error("{'base':{'scene':" SCENE "},'sweep':{'field':'scene.media[0].density.value',"
                 "'values':[1,'x']}}",
                 0, XS_EINVALID_FIELD, "sweep.values[1]", "frame 1");
    expect_error("{'base':{'scene':" SCENE "},'sweep':[{'field':'render.max_spp','values':[1]},"
                 "{'field':'scene.media[0].g','values':[0,2]}]}",
                 0, XS_EINVALID_FIELD, "sweep[1]", "need the same count");
    expect_error("{'base':{'scene':" SCENE "},'camera_path':{'frames':3,"
                 "'from':{'eye':[0,1,0]},'to':{'eye':[0,1,5]}}}",
                 0, XS_EINVALID_FIELD, "camera_path", "frame 0: scene.camera");
    expect_error("{'base':{'scene':" SCENE "},'camera_path':{'frames':3,"
                 "'from':{'eye':[0,1,0]},'to':{}}}",
                 0, XS_EMISSING_FIELD, "camera_path.to.eye", "same camera fields");
    expect_error("{'base':{'scene':" SCENE "},'camera_path':{'frames':3,'from':{'eye':[0,1]},"
                 "'to':{'eye':[0,1,5]}}}",
                 0, XS_EINVALID_FIELD, "camera_path.from.eye", "array of 3 numbers");
    expect_error("{'base':{'scene':" SCENE "},'camera_path':{'frames':3,'from':{'eye':[0,1,9]},"
                 "'to':{'eye':[0,1,5]}},'sweep':{'field':'render.max_spp','values':[1,2]}}",
                 0, XS_EINVALID_FIELD, "camera_path.frames", "must agree");
    expect_error("{'base':{'scene':" SCENE "},'sweep':{'field':'media[0].g','values':[0]}}", 0,
                 XS_EINVALID_FIELD, "sweep.field", "scene.media[0].g");
    expect_error("{'base':{'scene':" SCENE "},'sweep':{'field':'scene.media[3].g','values':[0]}}",
                 0, XS_EINVALID_FIELD, "sweep.field", "does not exist");
    expect_error("{'base':{'scene':" SCENE "},'sweep':{'field':'render.max_spp','from':1,"
                 "'to':2}}",
                 0, XS_EMISSING_FIELD, "sweep.steps", "required");
    expect_error("{'base':{'scene':" SCENE "},'sweep':{'field':'scene.media[0].g','from':0,"
                 "'to':1,'steps':2,'spacing':'log'}}",
                 0, XS_EINVALID_FIELD, "sweep", "above 0");
    expect_error("{'base':{'scene':" SCENE "},'sweep':{'field':'render.max_spp','values':[1],"
                 "'bogus':1}}",
                 0, XS_EUNKNOWN_FIELD, "sweep.bogus", "unknown field");
    expect_error("{'base':{'scene':" SCENE ",'film':{'width':-1}},"
                 "'sweep':{'field':'render.max_spp','values':[1]}}",
                 0, XS_EINVALID_FIELD, "base.film.width", "base.film.width: must be");
    expect_error("{'base':{'scene':" SCENE "}}", 0, XS_EMISSING_FIELD, "",
                 "needs a sweep or a camera_path");
    expect_error("{'base':{'scene':" SCENE "},'camera_path':{'frames':5,"
                 "'from':{'fov_deg':30},'to':{'fov_deg':50}}}",
                 4, XS_ETOO_LARGE, "camera_path.frames", "1..4");
    snprintf(text, sizeof text,
             "{'jobs':[%s,{'base':%s,'sweep':{'field':'render.max_spp','values':[1,2,3]}}]}", J, J);
    expect_error(text, 3, XS_ETOO_LARGE, "jobs", "more than 3 jobs");
    expect_error("{'jobs':[]}", 0, XS_EINVALID_FIELD, "jobs", "non-empty");
    expect_error("{'jobs':[1]}", 0, XS_EINVALID_FIELD, "jobs[0]", "job or a generator");
    expect_error("{'jobs':[{'scene':" SCENE "}],'extra':1}", 0, XS_EUNKNOWN_FIELD, "extra",
                 "unknown");
    expect_error("[1]", 0, XS_EINVALID_FIELD, "", "must be a JSON object");
    expect_error("{'jobs':[{'scene_path':'missing.json'}]}", 0, XS_EBAD_FILE, "jobs[0].scene_path",
                 "missing.json");
}

int main(void)
{
    snprintf(root, sizeof root, "/tmp/xs-test-batch-XXXXXX");
    if (!mkdtemp(root))
        XS_SKIP("cannot make a temporary folder");
    test_jsonpath();
    test_camera_path();
    test_sweeps();
    test_scene_path();
    test_errors();
    char path[1024];
    snprintf(path, sizeof path, "%s/s.json", root);
    unlink(path);
    rmdir(root);
    printf("%d checks, %d failures\n", xs_test_checks, xs_test_failures);
    return xs_test_failures ? 1 : 0;
}
