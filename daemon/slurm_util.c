/* Helpers of the Slurm backend (see slurm_util.h). */
#include "daemon/slurm_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Copies the field that ends at the next '|' (or the line's end) into dst. */
static const char *field(const char *s, char *dst, size_t cap, bool last)
{
    const char *end = last ? s + strlen(s) : strchr(s, '|');
    if (!end)
        return NULL;
    size_t n = (size_t)(end - s);
    while (last && n && (s[n - 1] == '\n' || s[n - 1] == '\r' || s[n - 1] == ' '))
        n--;
    if (n >= cap)
        return NULL;
    memcpy(dst, s, n);
    dst[n] = 0;
    return last ? end : end + 1;
}

int xs_slurm_parse_squeue(const char *line, xs_slurm_rec_t *rec)
{
    char id[32];
    const char *s = line;
    memset(rec, 0, sizeof *rec);
    if (!(s = field(s, id, sizeof id, false)) ||
        !(s = field(s, rec->tasks, sizeof rec->tasks, false)) ||
        !(s = field(s, rec->state, sizeof rec->state, false)) ||
        !field(s, rec->node, sizeof rec->node, true))
        return -1;
    char *end;
    long long a = strtoll(id, &end, 10);
    if (end == id || *end || a <= 0 || !rec->state[0])
        return -1;
    rec->array = a;
    char *pct = strchr(rec->tasks, '%');
    if (pct)
        *pct = 0;
    /* Older squeue versions bracket pending sets: "[4-7]". */
    if (rec->tasks[0] == '[') {
        size_t n = strlen(rec->tasks);
        memmove(rec->tasks, rec->tasks + 1, n);
        char *close = strchr(rec->tasks, ']');
        if (close)
            *close = 0;
    }
    if (!strcmp(rec->node, "(null)"))
        rec->node[0] = 0;
    return 0;
}

bool xs_slurm_tasks_contain(const char *tasks, int t)
{
    const char *s = tasks;
    while (*s) {
        char *end;
        long lo = strtol(s, &end, 10), hi = lo;
        if (end == s)
            return false;
        s = end;
        if (*s == '-') {
            hi = strtol(s + 1, &end, 10);
            if (end == s + 1)
                return false;
            s = end;
        }
        if (*s == ':') /* a step, "0-15:4" */
        {
            long step = strtol(s + 1, &end, 10);
            s = end;
            if (step > 0 && t >= lo && t <= hi && (t - lo) % step == 0)
                return true;
        } else if (t >= lo && t <= hi)
            return true;
        if (*s == ',')
            s++;
        else if (*s)
            return false;
    }
    return false;
}

bool xs_slurm_state_active(const char *state)
{
    static const char *const ended[] = {"COMPLETED", "FAILED",       "CANCELLED",     "TIMEOUT",
                                        "NODE_FAIL", "PREEMPTED",    "OUT_OF_MEMORY", "BOOT_FAIL",
                                        "DEADLINE",  "SPECIAL_EXIT", "REVOKED"};
    for (size_t i = 0; i < sizeof ended / sizeof *ended; i++)
        if (!strncmp(state, ended[i], strlen(ended[i])))
            return false;
    return true;
}

int xs_slurm_shell_quote(const char *s, xs_buf_t *out)
{
    if (xs_buf_append(out, "'", 1))
        return -1;
    for (; *s; s++) {
        int rc = *s == '\'' ? xs_buf_append_str(out, "'\\''") : xs_buf_append(out, s, 1);
        if (rc)
            return -1;
    }
    return xs_buf_append(out, "'", 1);
}

int xs_slurm_split_args(const char *s, char ***argv)
{
    *argv = NULL;
    size_t n = 0, cap = 4;
    char **v = calloc(cap + 1, sizeof *v);
    if (!v)
        return -1;
    while (s && *s) {
        while (*s == ' ' || *s == '\t')
            s++;
        if (!*s)
            break;
        size_t len = strcspn(s, " \t");
        if (n == cap) {
            char **nv = realloc(v, (cap * 2 + 1) * sizeof *v);
            if (!nv) {
                xs_slurm_free_args(v);
                return -1;
            }
            v = nv;
            cap *= 2;
        }
        if (!(v[n] = strndup(s, len))) {
            xs_slurm_free_args(v);
            return -1;
        }
        v[++n] = NULL;
        s += len;
    }
    *argv = v;
    return (int)n;
}

void xs_slurm_free_args(char **argv)
{
    if (!argv)
        return;
    for (char **p = argv; *p; p++)
        free(*p);
    free(argv);
}

int xs_slurm_add_node(char *list, size_t cap, const char *node)
{
    size_t n = strlen(node);
    if (!n)
        return 0;
    for (const char *p = list; (p = strstr(p, node));) {
        if ((p == list || p[-1] == ',') && (p[n] == ',' || !p[n]))
            return 0;
        p += n;
    }
    size_t len = strlen(list);
    if (len + n + 2 > cap)
        return 0;
    snprintf(list + len, cap - len, "%s%s", len ? "," : "", node);
    return 1;
}

void xs_slurm_log_tail(const char *text, size_t len, size_t max, char *out, size_t n)
{
    if (!n)
        return;
    while (len && (text[len - 1] == '\n' || text[len - 1] == ' '))
        len--;
    size_t from = len > max ? len - max : 0;
    while (from && from < len && text[from - 1] != '\n')
        from++;
    size_t o = 0;
    for (size_t i = from; i < len && o + 4 < n; i++) {
        if (text[i] == '\n') {
            memcpy(out + o, " | ", 3);
            o += 3;
        } else
            out[o++] = text[i];
    }
    out[o] = 0;
}

unsigned xs_slurm_hash(const char *s)
{
    unsigned h = 2166136261u;
    for (; *s; s++)
        h = (h ^ (unsigned char)*s) * 16777619u;
    return h;
}

/* One limit: both soft and hard set to hard (the soft one then lowered to soft); when the
 * node's hard limit is already lower, the soft one alone is tried, and if that fails too the
 * node's stricter limit stands, which is as safe. 0 sets nothing. */
static int ulimit_line(xs_buf_t *b, char flag, unsigned long long soft, unsigned long long hard)
{
    if (!soft)
        return 0;
    if (hard != soft)
        return xs_buf_printf(b,
                             "ulimit -%c %llu 2>/dev/null; ulimit -S -%c %llu 2>/dev/null || :\n",
                             flag, hard, flag, soft);
    return xs_buf_printf(b, "ulimit -%c %llu 2>/dev/null || ulimit -S -%c %llu 2>/dev/null || :\n",
                         flag, soft, flag, soft);
}

/* At least 1 of a unit when any limit is given, so that a tiny limit is not "no limit". */
static unsigned long long units(size_t bytes, size_t unit)
{
    return bytes ? (bytes / unit ? bytes / unit : 1) : 0;
}

/* The ulimit lines of lim: dash and bash (as sh, in POSIX mode) take -v in KiB, -f in 512-byte
 * blocks and -t in seconds; the CPU limit's hard one is 5 s later, as for local workers. */
static int limit_lines(const xs_slurm_limits_t *lim, xs_buf_t *b)
{
    int rc = xs_buf_append_str(b, "# The local workers' limits (xsd's isolation.h).\n"
                                  "ulimit -c 0 2>/dev/null || :\ntrap '' XFSZ\n");
    if (rc || !lim)
        return rc;
    unsigned long long as = units(lim->as_bytes, 1024), fs = units(lim->fsize_bytes, 512);
    unsigned long long cpu = lim->cpu_seconds > 0 ? (unsigned long long)lim->cpu_seconds : 0;
    unsigned long long nofile = lim->nofile > 0 ? (unsigned long long)lim->nofile : 0;
    return ulimit_line(b, 'v', as, as) || ulimit_line(b, 't', cpu, cpu + 5) ||
           ulimit_line(b, 'n', nofile, nofile) || ulimit_line(b, 'f', fs, fs);
}

char *xs_slurm_task_script(const char *worker, const char *dir, const char *scene_root, int threads,
                           const char *job, const xs_slurm_limits_t *lim)
{
    xs_buf_t b = XS_BUF_INIT, tsv = XS_BUF_INIT;
    char nthreads[32];
    snprintf(nthreads, sizeof nthreads, "%d", threads);
    int rc = xs_buf_printf(&tsv, "%s/slurm/tiles.tsv", dir) ||
             xs_buf_printf(&b,
                           "#!/bin/sh\n# xsd: one tile of job %s per Slurm array task "
                           "(deploy/slurm/README.md).\n# The arguments are the array's tiles: "
                           "task I renders argument I+1.\n"
                           "i=${SLURM_ARRAY_TASK_ID:?not a Slurm array task}\n"
                           "if [ \"$i\" -ge \"$#\" ]; then\n"
                           "    echo \"task.sh: array task $i but only $# tiles given\" >&2\n"
                           "    exit 2\nfi\nshift \"$i\"\nXS_TILE=$1\nexport XS_TILE\n",
                           job) ||
             limit_lines(lim, &b) || xs_buf_append_str(&b, "exec ");
    const char *parts[] = {worker,     "serve",     "--job",  dir,       "--scene-root",
                           scene_root, "--threads", nthreads, "--tiles", tsv.data};
    for (size_t i = 0; !rc && i < sizeof parts / sizeof *parts; i++)
        rc = xs_slurm_shell_quote(parts[i], &b) || xs_buf_append(&b, " ", 1);
    if (!rc)
        rc = xs_buf_append_str(&b, "--tile \"$XS_TILE\"\n");
    xs_buf_free(&tsv);
    if (rc) {
        xs_buf_free(&b);
        return NULL;
    }
    return xs_buf_steal(&b);
}

int xs_slurm_parse_max_array(const char *text)
{
    static const char key[] = "MaxArraySize";
    for (const char *p = text; p && *p; p = strchr(p, '\n') ? strchr(p, '\n') + 1 : NULL) {
        while (*p == ' ' || *p == '\t')
            p++;
        if (strncmp(p, key, sizeof key - 1))
            continue;
        p += sizeof key - 1;
        while (*p == ' ' || *p == '\t')
            p++;
        if (*p++ != '=')
            continue;
        char *end;
        long v = strtol(p, &end, 10);
        if (end == p || v < 0 || v > 100000000 || (*end && *end != '\n' && *end != ' '))
            continue;
        return (int)v;
    }
    return -1;
}

char *xs_slurm_tiles_table(const int (*rects)[4], int n)
{
    xs_buf_t b = XS_BUF_INIT;
    int rc = xs_buf_append_str(&b, "# tile x0 y0 x1 y1 (written by xsd)\n");
    for (int t = 0; !rc && t < n; t++)
        rc = xs_buf_printf(&b, "%d %d %d %d %d\n", t, rects[t][0], rects[t][1], rects[t][2],
                           rects[t][3]);
    if (rc) {
        xs_buf_free(&b);
        return NULL;
    }
    return xs_buf_steal(&b);
}
