/*
 * The one command-line parser (args.h). The walk over argv is in xs_args_parse; what a value
 * of each type may look like is in xs_args_set, which the daemon's config file reader calls
 * too, so a setting is checked the same way wherever it comes from.
 */
#include "proto/args.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Records a usage error about `what` (an option, or NULL for none) with a ready message. */
static int usage_error(xs_error_t *err, const char *what, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static int usage_error(xs_error_t *err, const char *what, const char *fmt, ...)
{
    if (!err || err->code)
        return XS_EUSAGE;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err->message, sizeof err->message, fmt, ap);
    va_end(ap);
    err->code = XS_EUSAGE;
    snprintf(err->field, sizeof err->field, "%s", what ? what : "");
    return XS_EUSAGE;
}

int xs_args_long(const char *what, const char *s, long lo, long hi, long *out, xs_error_t *err)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end || v < lo || v > hi)
        return usage_error(err, what, "%s: must be an integer in %ld..%ld, got \"%s\"", what, lo,
                           hi, s);
    *out = v;
    return 0;
}

int xs_args_doubles(const char *what, const char *s, double *out, int n, xs_error_t *err)
{
    const char *p = s;
    for (int i = 0; i < n; i++) {
        char *end;
        errno = 0;
        double v = strtod(p, &end);
        if (end == p || errno || !isfinite(v) || (i + 1 < n ? *end != ',' : *end != '\0')) {
            if (n == 1)
                return usage_error(err, what, "%s: must be a finite number, got \"%s\"", what, s);
            return usage_error(
                err, what, "%s: must be %d comma-separated finite numbers, got \"%s\"", what, n, s);
        }
        out[i] = v;
        p = end + 1;
    }
    return 0;
}

int xs_args_ints(const char *what, const char *s, int *out, int n, long lo, long hi,
                 xs_error_t *err)
{
    const char *p = s;
    for (int i = 0; i < n; i++) {
        char *end;
        errno = 0;
        long v = strtol(p, &end, 10);
        if (errno || end == p || v < lo || v > hi || (i + 1 < n ? *end != ',' : *end != '\0'))
            return usage_error(err, what,
                               "%s: must be %d comma-separated integers in %ld..%ld, got \"%s\"",
                               what, n, lo, hi, s);
        out[i] = (int)v;
        p = end + 1;
    }
    return 0;
}

/* "64M", "1k", "2GiB", "1048576" (binary multiples) into *out; -1 if it is none of those. */
static int parse_bytes(const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || errno || !isfinite(v))
        return -1;
    switch (toupper((unsigned char)*end)) {
    case 'K':
        v *= 1024.0;
        end++;
        break;
    case 'M':
        v *= 1024.0 * 1024.0;
        end++;
        break;
    case 'G':
        v *= 1024.0 * 1024.0 * 1024.0;
        end++;
        break;
    default:
        break;
    }
    if (toupper((unsigned char)*end) == 'I' && toupper((unsigned char)end[1]) == 'B')
        end += 2;
    else if (toupper((unsigned char)*end) == 'B')
        end++;
    if (*end)
        return -1;
    *out = v;
    return 0;
}

int xs_args_set(const xs_args_opt_t *o, const char *value, const char *where, xs_error_t *err)
{
    double v;
    char *end;
    if (!value && o->type != XS_ARGS_BOOL)
        return usage_error(err, where, "%s: needs a value", where);
    switch (o->type) {
    case XS_ARGS_BOOL:
        if (!value || !strcmp(value, "true") || !strcmp(value, "yes") || !strcmp(value, "1"))
            *(bool *)o->dest = true;
        else if (!strcmp(value, "false") || !strcmp(value, "no") || !strcmp(value, "0"))
            *(bool *)o->dest = false;
        else
            return usage_error(err, where, "%s: must be true or false, got \"%s\"", where, value);
        return 0;
    case XS_ARGS_STRING:
        *(const char **)o->dest = value;
        return 0;
    case XS_ARGS_COPY: {
        if (!*value)
            return usage_error(err, where, "%s: needs a non-empty value", where);
        char *copy = strdup(value);
        if (!copy)
            return xs_error_set(err, XS_ENOMEM, where, "out of memory");
        char **slot = o->dest;
        free(*slot);
        *slot = copy;
        return 0;
    }
    case XS_ARGS_LIST: {
        xs_args_list_t *list = o->dest;
        if (list->n >= XS_ARGS_LIST_MAX)
            return usage_error(err, where, "%s: given more than %d times", where, XS_ARGS_LIST_MAX);
        list->v[list->n++] = value;
        return 0;
    }
    case XS_ARGS_INT:
        errno = 0;
        v = strtod(value, &end);
        if (end == value || *end || errno || v != floor(v) || v < o->min || v > o->max)
            return usage_error(err, where, "%s: must be an integer in %.0f..%.0f, got \"%s\"",
                               where, o->min, o->max, value);
        *(int *)o->dest = (int)v;
        return 0;
    case XS_ARGS_DOUBLE:
        errno = 0;
        v = strtod(value, &end);
        if (end == value || *end || errno || !isfinite(v) || v < o->min || v > o->max)
            return usage_error(err, where, "%s: must be a number in %g..%g, got \"%s\"", where,
                               o->min, o->max, value);
        *(double *)o->dest = v;
        return 0;
    case XS_ARGS_BYTES:
        if (parse_bytes(value, &v) || v < o->min || v > o->max || v != floor(v))
            return usage_error(err, where,
                               "%s: must be a byte count (e.g. 65536, 64K, 64M) in %.0f..%.0f, "
                               "got \"%s\"",
                               where, o->min, o->max, value);
        *(size_t *)o->dest = (size_t)v;
        return 0;
    }
    return xs_error_set(err, XS_EINTERNAL, where, "unknown option type %d", (int)o->type);
}

static const xs_args_opt_t *find_in(const xs_args_opt_t *t, const char *name, size_t len)
{
    for (; t && t->name; t++) {
        if (strlen(t->name) == len && !strncmp(t->name, name, len))
            return t;
        if (t->alias && strlen(t->alias) == len && !strncmp(t->alias, name, len))
            return t;
    }
    return NULL;
}

const xs_args_opt_t *xs_args_find(const xs_args_opt_t *opts, const xs_args_opt_t *more,
                                  const char *name)
{
    size_t len = strlen(name);
    const xs_args_opt_t *o = find_in(opts, name, len);
    return o ? o : find_in(more, name, len);
}

static bool is_option(const xs_args_spec_t *spec, const char *a)
{
    if (a[0] != '-' || a[1] == '\0')
        return false;
    if ((spec->flags & XS_ARGS_NEGATIVE_POSITIONAL) && isdigit((unsigned char)a[1]))
        return false;
    return true;
}

int xs_args_parse(const xs_args_spec_t *spec, int argc, char **argv, const char **pos, int *npos,
                  xs_error_t *err)
{
    *npos = 0;
    bool only_pos = false;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!only_pos && !strcmp(a, "--")) {
            only_pos = true;
            continue;
        }
        if (only_pos || !is_option(spec, a)) {
            if (spec->max_pos >= 0 && *npos >= spec->max_pos)
                return usage_error(err, NULL, "unexpected argument \"%s\" (see %s --help)", a,
                                   spec->prog);
            pos[(*npos)++] = a;
            if (spec->flags & XS_ARGS_STOP_AT_POSITIONAL)
                only_pos = true;
            continue;
        }
        if (!strcmp(a, "-h") || !strcmp(a, "--help"))
            return XS_ARGS_HELP;
        /* Only a long option carries its value after '=': "-o=x" is not a spelling of -o. */
        const char *eq = strncmp(a, "--", 2) ? NULL : strchr(a, '=');
        size_t len = eq ? (size_t)(eq - a) : strlen(a);
        const xs_args_opt_t *o = find_in(spec->opts, a, len);
        if (!o)
            o = find_in(spec->more, a, len);
        if (!o)
            return usage_error(err, NULL, "unknown flag %.*s (see %s --help)", (int)len, a,
                               spec->prog);
        /* Errors name the option as the user spelled it ("-o", not "--output"). */
        char spelled[XS_ERROR_FIELD_MAX];
        snprintf(spelled, sizeof spelled, "%.*s", (int)len, a);
        const char *value = eq ? eq + 1 : NULL;
        if (!value && o->type != XS_ARGS_BOOL) {
            if (i + 1 >= argc)
                return usage_error(err, spelled, "%s: needs a value", spelled);
            value = argv[++i];
        }
        int rc = xs_args_set(o, value, spelled, err);
        if (rc)
            return rc;
    }
    return 0;
}

static void help_rows(const xs_args_opt_t *t, FILE *fp)
{
    for (; t && t->name; t++) {
        if (!t->help)
            continue;
        char left[64];
        const char *meta = t->type == XS_ARGS_BOOL ? "" : t->metavar ? t->metavar : "V";
        snprintf(left, sizeof left, "%s%s%s%s%s", t->alias ? t->alias : "", t->alias ? ", " : "",
                 t->name, *meta ? " " : "", meta);
        if (strlen(left) > 24)
            fprintf(fp, "  %s\n  %-24s %s\n", left, "", t->help);
        else
            fprintf(fp, "  %-24s %s\n", left, t->help);
    }
}

void xs_args_help(const xs_args_spec_t *spec, FILE *fp)
{
    fprintf(fp, "usage: %s%s%s\n", spec->prog, spec->synopsis ? " " : "",
            spec->synopsis ? spec->synopsis : "");
    help_rows(spec->opts, fp);
    if (spec->more && spec->more->name) {
        fprintf(fp, "%s:\n", spec->more_title ? spec->more_title : "more options");
        help_rows(spec->more, fp);
    }
    if (spec->notes)
        fputs(spec->notes, fp);
}
