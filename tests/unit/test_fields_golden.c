/*
 * The golden corpus of the JSON readers (issue 15, "one vocabulary"): every answer the scene,
 * job and batch parsers give on a broad set of inputs, compared byte for byte with the answers
 * recorded in tests/data/fields/golden.txt, so that a change to how fields are read cannot
 * change a message, a default or a parsed value without the golden file changing with it.
 *
 * Inputs: every shipped scene (scenes/, scenes/validation/, tests/data/), each read as a scene
 * file, inline in a job and by scene_path; the fuzz corpora of the scene, job and batch
 * targets against the fuzzers' scratch scene root (tests/fuzz/fuzz_support.c); and the
 * hand-made cases that tests/data/fields/make_cases.py writes into the build folder (every
 * field of a full scene, job and batch with a wrong type, out of range, an unknown, duplicate
 * or note key; their successes show a hash of the dump, to keep the golden file small).
 *
 * An answer is "error CODE field=FIELD" and the message, or "ok" and a canonical dump of the
 * parsed value: every member of the scene struct (doubles in %a, so equal text means equal
 * bits), the job's canonical JSON and scene text, the batch's jobs. Absolute paths of the
 * source tree and of the scratch root are written $SRC and $ROOT.
 *
 * XS_GOLDEN_RECORD=FILE writes the answers to FILE instead of comparing (how golden.txt is
 * made: run it at the commit whose answers are wanted).
 */
#include <dirent.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/batch.h"
#include "proto/buf.h"
#include "proto/job.h"
#include "proto/scene.h"

#include "tests/fuzz/fuzz_support.h"

static xs_buf_t out = XS_BUF_INIT;
static bool hash_dumps; /* the hand-made cases: a success shows its dump's FNV-1a hash */
static const char *src_root;
static const char *scratch_root;

/* Appends text with the two roots replaced and bytes outside printable ASCII escaped, newlines
 * too unless keep_lines (text this file formats, whose lines are the golden file's). */
static void put_raw(const char *s, bool keep_lines)
{
    size_t ns = strlen(src_root), nr = strlen(scratch_root);
    while (*s) {
        if (nr && strncmp(s, scratch_root, nr) == 0) {
            xs_buf_printf(&out, "$ROOT");
            s += nr;
        } else if (ns && strncmp(s, src_root, ns) == 0) {
            xs_buf_printf(&out, "$SRC");
            s += ns;
        } else {
            unsigned char ch = (unsigned char)*s++;
            if (ch == '\n' && keep_lines)
                xs_buf_printf(&out, "\n");
            else if (ch == '\\' || ch < 0x20 || ch >= 0x7f)
                xs_buf_printf(&out, "\\x%02x", ch);
            else
                xs_buf_printf(&out, "%c", ch);
        }
    }
}

/* Text from the parsers: messages, fields, names, JSON. */
static void put_text(const char *s)
{
    put_raw(s, false);
}

/* Formats a line of the golden file; %s arguments must not hold newlines. */
__attribute__((format(printf, 1, 2))) static void put(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    char *line = NULL;
    if (vasprintf(&line, fmt, ap) < 0)
        line = NULL;
    va_end(ap);
    put_raw(line ? line : "(out of memory)", true);
    free(line);
}

static void put_vec(const char *name, xs_vec3_t v)
{
    put(" %s=[%a,%a,%a]", name, v.x, v.y, v.z);
}

static void put_transform(const xs_transform_t *t)
{
    put_vec("scale", t->scale);
    put_vec("rotate_deg", t->rotate_deg);
    put_vec("translate", t->translate);
}

/* Every member of the scene, one line per object. */
static void dump_scene(const xs_scene_t *s)
{
    put("film %d %d %llu\n", s->film.width, s->film.height, (unsigned long long)s->film.seed);
    put("camera");
    put_vec("eye", s->camera.eye);
    put_vec("look_at", s->camera.look_at);
    put_vec("up", s->camera.up);
    put(" fov=%a\n", s->camera.fov_deg);
    for (size_t i = 0; i < s->n_materials; i++) {
        const xs_material_t *m = &s->materials[i];
        put("material %s type=%d", m->name, (int)m->type);
        put_vec("albedo", m->albedo);
        put(" roughness=%a ior=%a", m->roughness, m->ior);
        put_vec("radiance", m->radiance);
        put("\n");
    }
    for (size_t i = 0; i < s->n_shapes; i++) {
        const xs_shape_t *sh = &s->shapes[i];
        put("shape type=%d material=%d", (int)sh->type, sh->material);
        put_vec("center", sh->center);
        put(" radius=%a", sh->radius);
        put_vec("origin", sh->origin);
        put_vec("edge_u", sh->edge_u);
        put_vec("edge_v", sh->edge_v);
        put(" file=%s", sh->file ? sh->file : "(null)");
        put_transform(&sh->transform);
        put("\n");
    }
    for (size_t i = 0; i < s->n_lights; i++) {
        const xs_light_t *l = &s->lights[i];
        put("light type=%d", (int)l->type);
        put_vec("position", l->position);
        put_vec("direction", l->direction);
        put_vec("intensity", l->intensity);
        put(" cone=%a falloff=%a", l->cone_deg, l->falloff_deg);
        put_vec("origin", l->origin);
        put_vec("edge_u", l->edge_u);
        put_vec("edge_v", l->edge_v);
        put_vec("radiance", l->radiance);
        put_vec("irradiance", l->irradiance);
        put("\n");
    }
    for (size_t i = 0; i < s->n_media; i++) {
        const xs_medium_t *m = &s->media[i];
        const xs_density_t *d = &m->density;
        put("medium bounded=%d", (int)m->bounded);
        put_vec("min", m->bmin);
        put_vec("max", m->bmax);
        put_vec("sigma_a", m->sigma_a);
        put_vec("sigma_s", m->sigma_s);
        put_vec("emission", m->emission);
        put(" g=%a has_transform=%d", m->g, (int)m->has_transform);
        put_transform(&m->transform);
        put("\n  density type=%d value=%a base=%a falloff=%a y0=%a offset=%a", (int)d->type,
            d->value, d->base, d->falloff, d->y0, d->offset);
        put_vec("gradient", d->gradient);
        put(" octaves=%d frequency=%a amplitude=%a seed=%llu file=%s scale=%a n_blobs=%zu\n",
            d->octaves, d->frequency, d->amplitude, (unsigned long long)d->seed,
            d->file ? d->file : "(null)", d->scale, d->n_blobs);
        for (size_t b = 0; b < d->n_blobs; b++) {
            put("  blob");
            put_vec("center", d->blobs[b].center);
            put(" radius=%a density=%a\n", d->blobs[b].radius, d->blobs[b].density);
        }
    }
    const xs_integrator_t *in = &s->integrator;
    put("integrator max_depth=%d rr_depth=%d method=%d step=%a clamp=%a,%a filter=%a "
        "estimator=%d light_tracing=%d light_paths=%a\n",
        in->max_depth, in->rr_depth, (int)in->method, in->step, in->sample_clamp_direct,
        in->sample_clamp_indirect, in->filter_glossy, (int)in->estimator, (int)in->light_tracing,
        in->light_paths);
    put("root=%s base_dir=%s\n", s->root ? s->root : "(null)",
        s->base_dir ? s->base_dir : "(null)");
    put("hash=%016llx geometry=%016llx camera=%016llx lights=%016llx\n",
        (unsigned long long)xs_scene_hash(s), (unsigned long long)xs_scene_hash_geometry(s),
        (unsigned long long)xs_scene_hash_camera(s), (unsigned long long)xs_scene_hash_lights(s));
}

static void put_error(int rc, const xs_error_t *err)
{
    put("error %d %s field=", rc, xs_err_name(err->code));
    put_text(err->field);
    put("\n");
    put_text(err->message);
    put("\n");
}

static void dump_job(const xs_job_t *job)
{
    char *json = NULL;
    xs_error_t err = {0};
    put("name=");
    put_text(job->name);
    put(" priority=%d film_set=%d%d%d\n", job->priority, (int)job->film_width_set,
        (int)job->film_height_set, (int)job->film_seed_set);
    if (xs_job_to_json(job, &json, &err) == 0) {
        put_text(json);
        put("\n");
    }
    free(json);
    char *text = xs_job_scene_text(job);
    put("scene_text=");
    put_text(text ? text : "(null)");
    put("\n");
    free(text);
    dump_scene(job->scene);
}

/* Starts a success's dump: with hash_dumps it goes to a side buffer that end_dump hashes. */
static xs_buf_t saved;

static void begin_dump(void)
{
    if (!hash_dumps) {
        put("ok\n");
        return;
    }
    saved = out;
    xs_buf_init(&out);
}

static void end_dump(void)
{
    if (!hash_dumps)
        return;
    uint64_t h = UINT64_C(0xcbf29ce484222325);
    for (size_t i = 0; i < out.len; i++) {
        h ^= (unsigned char)out.data[i];
        h *= UINT64_C(0x100000001b3);
    }
    xs_buf_free(&out);
    out = saved;
    put("ok dump=%016llx\n", (unsigned long long)h);
}

static void run_scene(const char *text, size_t len, const char *base, const char *root)
{
    xs_scene_t *s = NULL;
    xs_error_t err = {0};
    int rc = xs_scene_parse(text, len, base, root, &s, &err);
    if (rc) {
        put_error(rc, &err);
        return;
    }
    begin_dump();
    dump_scene(s);
    end_dump();
    xs_scene_free(s);
}

static void run_job(const char *text, size_t len, const char *root)
{
    xs_job_t *job = NULL;
    xs_error_t err = {0};
    int rc = xs_job_parse(text, len, NULL, root, &job, &err);
    if (rc) {
        put_error(rc, &err);
        return;
    }
    begin_dump();
    dump_job(job);
    end_dump();
    xs_job_free(job);
}

static void run_batch(const char *text, size_t len, const char *root)
{
    xs_batch_limits_t bl = {.max_jobs = 16};
    xs_batch_t *b = NULL;
    xs_error_t err = {0};
    int rc = xs_batch_parse(text, len, &bl, NULL, root, &b, &err);
    if (rc) {
        put_error(rc, &err);
        return;
    }
    begin_dump();
    put("name=");
    put_text(b->name);
    put(" jobs=%zu\n", b->n);
    for (size_t i = 0; i < b->n; i++) {
        put("job element=%d frame=%d\n", b->jobs[i].element, b->jobs[i].frame);
        put_text(b->jobs[i].job_json);
        put("\n");
    }
    end_dump();
    xs_batch_free(b);
}

static char *read_all(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    xs_buf_t b = XS_BUF_INIT;
    char chunk[65536];
    size_t n;
    while ((n = fread(chunk, 1, sizeof chunk, f)) > 0)
        xs_buf_append(&b, chunk, n);
    fclose(f);
    *len = b.len;
    xs_buf_append(&b, "", 1); /* a terminator beyond len */
    return b.data;
}

static int name_cmp(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* The names of the regular entries of dir ending in suffix ("" for all), sorted. */
static size_t list_dir(const char *dir, const char *suffix, char ***names)
{
    *names = NULL;
    DIR *d = opendir(dir);
    if (!d)
        return 0;
    size_t n = 0, cap = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        size_t l = strlen(e->d_name), ls = strlen(suffix);
        if (e->d_name[0] == '.' || l < ls || strcmp(e->d_name + l - ls, suffix) != 0 ||
            strcmp(e->d_name, "README.md") == 0)
            continue;
        if (n == cap) {
            cap = cap ? cap * 2 : 16;
            *names = realloc(*names, cap * sizeof **names);
        }
        (*names)[n++] = strdup(e->d_name);
    }
    closedir(d);
    if (n)
        qsort(*names, n, sizeof **names, name_cmp);
    return n;
}

static void free_names(char **names, size_t n)
{
    for (size_t i = 0; i < n; i++)
        free(names[i]);
    free(names);
}

/* A shipped scene: as a file, inline in a job, by scene_path with a film override. */
static void shipped_scenes(const char *rel_dir)
{
    char dir[4096];
    snprintf(dir, sizeof dir, "%s/%s", src_root, rel_dir);
    char **names;
    size_t n = list_dir(dir, ".json", &names);
    for (size_t i = 0; i < n; i++) {
        char path[8192];
        snprintf(path, sizeof path, "%s/%s", dir, names[i]);
        size_t len = 0;
        char *text = read_all(path, &len);
        put("== scene-file %s/%s\n", rel_dir, names[i]);
        xs_scene_t *s = NULL;
        xs_error_t err = {0};
        int rc = xs_scene_load_file(path, src_root, &s, &err);
        if (rc) {
            put_error(rc, &err);
        } else {
            put("ok\n");
            dump_scene(s);
        }
        xs_scene_free(s);

        put("== job-inline %s/%s\n", rel_dir, names[i]);
        xs_buf_t job = XS_BUF_INIT;
        xs_buf_printf(&job, "{\"scene\": %s, \"render\": {\"mode\": \"gold\"}}", text);
        run_job(job.data, job.len, dir);
        xs_buf_free(&job);

        put("== job-path %s/%s\n", rel_dir, names[i]);
        xs_buf_t jp = XS_BUF_INIT;
        xs_buf_printf(&jp, "{\"scene_path\": \"%s\", \"film\": {\"width\": 8, \"seed\": 5}}",
                      names[i]);
        run_job(jp.data, jp.len, dir);
        xs_buf_free(&jp);
        free(text);
    }
    free_names(names, n);
}

/* The fuzz corpus of one target, read as that target reads it. */
static void fuzz_corpus(const char *kind, const char *sub)
{
    char dir[4096];
    snprintf(dir, sizeof dir, "%s/tests/fuzz/%s/%s", src_root, sub, kind);
    char **names;
    size_t n = list_dir(dir, "", &names);
    for (size_t i = 0; i < n; i++) {
        char path[8192];
        snprintf(path, sizeof path, "%s/%s", dir, names[i]);
        size_t len = 0;
        char *text = read_all(path, &len);
        put("== fuzz-%s %s/%s\n", kind, sub, names[i]);
        if (!text)
            put("unreadable\n");
        else if (!strcmp(kind, "scene"))
            run_scene(text, len, scratch_root, scratch_root);
        else if (!strcmp(kind, "job"))
            run_job(text, len, scratch_root);
        else
            run_batch(text, len, scratch_root);
        free(text);
    }
    free_names(names, n);
}

/* The hand-made cases (XS_FIELDS_CASES, made by tests/data/fields/make_cases.py):
 * "READER<TAB>WHAT<TAB>JSON" a line. */
static int hand_cases(void)
{
    const char *path = getenv("XS_FIELDS_CASES");
    size_t len = 0;
    char *text = path ? read_all(path, &len) : NULL;
    if (!text) {
        fprintf(stderr, "test_fields_golden: cannot read the cases (XS_FIELDS_CASES=%s)\n",
                path ? path : "");
        return -1;
    }
    int line_no = 0;
    for (char *line = text, *next; line < text + len; line = next) {
        char *nl = memchr(line, '\n', (size_t)(text + len - line));
        next = nl ? nl + 1 : text + len;
        if (nl)
            *nl = '\0';
        line_no++;
        char *tab = strchr(line, '\t');
        char *tab2 = tab ? strchr(tab + 1, '\t') : NULL;
        if (!tab2 || line[0] == '#')
            continue;
        *tab = *tab2 = '\0';
        const char *what = tab + 1, *body = tab2 + 1;
        put("== case %d %s ", line_no, line);
        put_text(what);
        put("\n");
        if (!strcmp(line, "scene"))
            run_scene(body, strlen(body), scratch_root, scratch_root);
        else if (!strcmp(line, "job"))
            run_job(body, strlen(body), scratch_root);
        else if (!strcmp(line, "batch"))
            run_batch(body, strlen(body), scratch_root);
        else
            put("unknown reader\n");
    }
    free(text);
    return 0;
}

int main(void)
{
    src_root = getenv("XS_SOURCE_ROOT");
    if (!src_root) {
        fprintf(stderr, "test_fields_golden: XS_SOURCE_ROOT is not set\n");
        return 77;
    }
    scratch_root = fuzz_scene_root();

    shipped_scenes("scenes");
    shipped_scenes("scenes/validation");
    shipped_scenes("tests/data");
    const char *kinds[] = {"scene", "job", "batch"};
    for (int k = 0; k < 3; k++) {
        fuzz_corpus(kinds[k], "corpus");
        fuzz_corpus(kinds[k], "regress");
    }
    hash_dumps = true;
    if (hand_cases())
        return 1;

    const char *record = getenv("XS_GOLDEN_RECORD");
    if (record) {
        FILE *f = fopen(record, "wb");
        if (!f || fwrite(out.data, 1, out.len, f) != out.len || fclose(f) != 0) {
            fprintf(stderr, "test_fields_golden: cannot write %s\n", record);
            return 1;
        }
        printf("recorded %zu bytes in %s\n", out.len, record);
        xs_buf_free(&out);
        return 0;
    }

    char path[4096];
    snprintf(path, sizeof path, "%s/tests/data/fields/golden.txt", src_root);
    size_t glen = 0;
    char *golden = read_all(path, &glen);
    if (!golden) {
        fprintf(stderr, "test_fields_golden: cannot read %s\n", path);
        return 1;
    }
    int rc = 0;
    if (glen != out.len || memcmp(golden, out.data, glen) != 0) {
        /* Show the first entry that differs, expected then got. */
        size_t i = 0;
        while (i < glen && i < out.len && golden[i] == out.data[i])
            i++;
        size_t start = i;
        while (start > 0 && !(golden[start - 1] == '\n' && start + 2 < glen &&
                              golden[start] == '=' && golden[start + 1] == '='))
            start--;
        const char *g_end = strstr(golden + i, "\n== ");
        size_t g_n = g_end ? (size_t)(g_end - golden) - start : glen - start;
        char *o_end = NULL;
        if (i < out.len) {
            xs_buf_append(&out, "", 1);
            o_end = strstr(out.data + i, "\n== ");
        }
        size_t o_n = o_end ? (size_t)(o_end - out.data) - start : out.len - start;
        fprintf(stderr, "golden answers differ at byte %zu\n--- expected:\n%.*s\n--- got:\n%.*s\n",
                i, (int)(g_n < 4000 ? g_n : 4000), golden + start, (int)(o_n < 4000 ? o_n : 4000),
                out.data + start);
        rc = 1;
    } else {
        printf("all %zu bytes of answers match the golden corpus\n", out.len);
    }
    free(golden);
    xs_buf_free(&out);
    return rc;
}
