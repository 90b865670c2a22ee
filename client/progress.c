/*
 * Progress of a job being waited on, on stderr (stdout stays for the job id and --json).
 *
 * On a terminal it is one line redrawn in place: state, a bar, tiles, samples/s and ETA,
 * cut to the terminal's width. Anywhere else (a log file, a CI job, a pipe) it prints a plain
 * line each time the state or the count of finished or failed tiles changes, so a log holds
 * one line per step and nothing that depends on timing.
 *
 * Before the tiles are cut (the daemon reports "tiles": {"total": 0} until its prepass has
 * fixed them) there is no "0/0 tiles": the line says what the job is doing instead.
 */
#include "client/internal.h"

#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <unistd.h>

void xsc_progress_init(xsc_progress_t *p, FILE *fp)
{
    memset(p, 0, sizeof *p);
    p->fp = fp;
    const char *term = getenv("TERM");
    p->tty = isatty(fileno(fp)) && !(term && !strcmp(term, "dumb"));
    p->last_done = p->last_failed = p->last_total = -2;
}

static int term_columns(FILE *fp)
{
    struct winsize ws;
    if (ioctl(fileno(fp), TIOCGWINSZ, &ws) == 0 && ws.ws_col >= 20)
        return ws.ws_col;
    return 80;
}

/* What a job without tiles yet is doing, or NULL once its tiles are known (or it ended). */
static const char *stage_note(const xsc_job_t *j)
{
    if (j->tiles_total > 0 || xsc_job_state_final(j->state))
        return NULL;
    int st = xs_job_state_parse(j->state);
    if (st == XS_JOB_PREPASS)
        return "computing the XS-map, the tiles come next";
    if (st == XS_JOB_RENDERING)
        return "cutting the tiles";
    return "";
}

/* Samples per second and an ETA mean something only while tiles render. */
static bool rendering(const xsc_job_t *j)
{
    return xs_job_state_parse(j->state) == XS_JOB_RENDERING && j->tiles_total > 0;
}

/* The parts after the bar: "  12/32 tiles  1.2M samples/s  ETA 0:10", or the stage. */
static void fmt_tail(char *buf, size_t cap, const xsc_job_t *j)
{
    char v[64];
    size_t n = 0;
    buf[0] = '\0';
    const char *stage = stage_note(j);
    if (stage) {
        if (*stage)
            snprintf(buf, cap, "  %s", stage);
        return;
    }
    if (j->tiles_total >= 0)
        n += (size_t)snprintf(buf + n, cap - n, "  %ld/%ld tiles",
                              j->tiles_done < 0 ? 0 : j->tiles_done, j->tiles_total);
    if (j->tiles_failed > 0 && n < cap)
        n += (size_t)snprintf(buf + n, cap - n, " (%ld failed)", j->tiles_failed);
    if (!rendering(j))
        return;
    if (j->samples_per_second >= 0 && n < cap) {
        xsc_fmt_count(v, sizeof v, j->samples_per_second);
        n += (size_t)snprintf(buf + n, cap - n, "  %s samples/s", v);
    }
    if (j->eta_seconds >= 0 && n < cap) {
        xsc_fmt_clock(v, sizeof v, j->eta_seconds);
        snprintf(buf + n, cap - n, "  ETA %s", v);
    }
}

static void draw_bar(xsc_progress_t *p, const xsc_job_t *j)
{
    char head[160], tail[256], line[512];
    int cols = term_columns(p->fp);
    snprintf(head, sizeof head, "%s %-9s", j->id, j->state);
    fmt_tail(tail, sizeof tail, j);
    double f = xsc_job_fraction(j);
    int room = cols - 1 - (int)strlen(head) - (int)strlen(tail) - 8; /* " [" "] " "100%" */
    int bar = room > 40 ? 40 : room;
    if (f >= 0 && bar >= 10) {
        char cells[48];
        int full = (int)(f * bar + 0.5);
        for (int i = 0; i < bar; i++)
            cells[i] = i < full ? '#' : '-';
        cells[bar] = '\0';
        snprintf(line, sizeof line, "%s [%s] %3.0f%%%s", head, cells, 100 * f, tail);
    } else if (f >= 0) {
        snprintf(line, sizeof line, "%s %3.0f%%%s", head, 100 * f, tail);
    } else {
        snprintf(line, sizeof line, "%s%s", head, tail);
    }
    if ((int)strlen(line) > cols - 1)
        line[cols - 1] = '\0';
    fprintf(p->fp, "\r%s\033[K", line);
    fflush(p->fp);
    p->drawn = true;
}

static void plain_line(xsc_progress_t *p, const xsc_job_t *j)
{
    if (!strcmp(p->last_state, j->state) && p->last_done == j->tiles_done &&
        p->last_failed == j->tiles_failed && p->last_total == j->tiles_total)
        return;
    snprintf(p->last_state, sizeof p->last_state, "%s", j->state);
    p->last_done = j->tiles_done;
    p->last_failed = j->tiles_failed;
    p->last_total = j->tiles_total;
    fprintf(p->fp, "%s %s", j->id, j->state);
    const char *stage = stage_note(j);
    if (stage && *stage) {
        fprintf(p->fp, ": %s", stage);
    } else if (!stage && j->tiles_total >= 0) {
        double f = xsc_job_fraction(j);
        fprintf(p->fp, ": %ld/%ld tiles", j->tiles_done < 0 ? 0 : j->tiles_done, j->tiles_total);
        if (j->tiles_failed > 0)
            fprintf(p->fp, " (%ld failed)", j->tiles_failed);
        if (f >= 0)
            fprintf(p->fp, ", %.0f%%", 100 * f);
        char v[64];
        if (j->samples_per_second >= 0 && rendering(j)) {
            xsc_fmt_count(v, sizeof v, j->samples_per_second);
            fprintf(p->fp, ", %s samples/s", v);
        }
        if (j->eta_seconds >= 0 && rendering(j)) {
            xsc_fmt_clock(v, sizeof v, j->eta_seconds);
            fprintf(p->fp, ", ETA %s", v);
        }
    }
    fputc('\n', p->fp);
    fflush(p->fp);
}

void xsc_progress_update(xsc_progress_t *p, const xsc_job_t *job)
{
    if (!p)
        return;
    if (p->tty)
        draw_bar(p, job);
    else
        plain_line(p, job);
}

void xsc_progress_clear(xsc_progress_t *p)
{
    if (p && p->drawn) {
        fputs("\r\033[K", p->fp);
        fflush(p->fp);
        p->drawn = false;
    }
}

void xsc_progress_note(xsc_progress_t *p, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    FILE *fp = p ? p->fp : stderr;
    xsc_progress_clear(p);
    fputs("xsclient: ", fp);
    vfprintf(fp, fmt, ap);
    fputc('\n', fp);
    fflush(fp);
    va_end(ap);
}

void xsc_progress_end(xsc_progress_t *p, const xsc_job_t *job)
{
    if (!p)
        return;
    xsc_progress_update(p, job);
    if (p->drawn) {
        fputc('\n', p->fp);
        fflush(p->fp);
        p->drawn = false;
    }
}
