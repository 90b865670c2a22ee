/*
 * Jobs printed for people: the summary of `xsclient status`, the table of `xsclient list`,
 * and the number formats the progress display shares with them.
 *
 * Scripts are meant to use --json, which prints the daemon's own JSON instead; so this text
 * may change for readability, and fields the daemon did not send are simply left out.
 */
#include "client/internal.h"

#include <math.h>
#include <string.h>
#include <time.h>

void xsc_fmt_duration(char *buf, size_t cap, double s)
{
    if (s < 0 || !isfinite(s))
        snprintf(buf, cap, "-");
    else if (s < 1)
        snprintf(buf, cap, "%.0f ms", s * 1000);
    else if (s < 60)
        snprintf(buf, cap, "%.1f s", s);
    else if (s < 3600)
        snprintf(buf, cap, "%d min %02d s", (int)(s / 60), (int)fmod(s, 60));
    else
        snprintf(buf, cap, "%d h %02d min", (int)(s / 3600), (int)fmod(s / 60, 60));
}

void xsc_fmt_clock(char *buf, size_t cap, double s)
{
    if (s < 0 || !isfinite(s) || s > 359999) {
        snprintf(buf, cap, "-");
        return;
    }
    long t = (long)ceil(s);
    if (t >= 3600)
        snprintf(buf, cap, "%ld:%02ld:%02ld", t / 3600, t / 60 % 60, t % 60);
    else
        snprintf(buf, cap, "%ld:%02ld", t / 60, t % 60);
}

void xsc_fmt_count(char *buf, size_t cap, double v)
{
    if (v < 0 || !isfinite(v))
        snprintf(buf, cap, "-");
    else if (v < 1e3)
        snprintf(buf, cap, "%.0f", v);
    else if (v < 1e6)
        snprintf(buf, cap, "%.1fk", v / 1e3);
    else if (v < 1e9)
        snprintf(buf, cap, "%.1fM", v / 1e6);
    else
        snprintf(buf, cap, "%.1fG", v / 1e9);
}

void xsc_fmt_time(char *buf, size_t cap, double t)
{
    struct tm tm;
    time_t tt = (time_t)t;
    if (t < 0 || !isfinite(t) || !localtime_r(&tt, &tm) ||
        !strftime(buf, cap, "%Y-%m-%d %H:%M:%S", &tm))
        snprintf(buf, cap, "-");
}

/* "12/32 done, 2 rendering, 18 queued, 1 failed" with the unknown parts left out. */
static void fmt_tiles(char *buf, size_t cap, const xsc_job_t *j)
{
    buf[0] = '\0';
    if (j->tiles_total < 0)
        return;
    size_t n = (size_t)snprintf(buf, cap, "%ld/%ld done", j->tiles_done < 0 ? 0 : j->tiles_done,
                                j->tiles_total);
    if (j->tiles_rendering > 0 && n < cap)
        n += (size_t)snprintf(buf + n, cap - n, ", %ld rendering", j->tiles_rendering);
    if (j->tiles_queued > 0 && n < cap)
        n += (size_t)snprintf(buf + n, cap - n, ", %ld queued", j->tiles_queued);
    if (j->tiles_failed > 0 && n < cap)
        snprintf(buf + n, cap - n, ", %ld failed", j->tiles_failed);
}

void xsc_show_status(FILE *fp, const xsc_job_t *j)
{
    char a[64], b[64], c[64], tiles[160];
    fprintf(fp, "%s%s%s\n", j->id, j->name[0] ? "  " : "", j->name);
    fmt_tiles(tiles, sizeof tiles, j);
    fprintf(fp, "  state     %s%s%s%s\n", j->state[0] ? j->state : "?", tiles[0] ? " (tiles " : "",
            tiles, tiles[0] ? ")" : "");
    double f = xsc_job_fraction(j);
    if (f >= 0) {
        fprintf(fp, "  progress  %.1f%%", 100 * f);
        if (j->samples_total > 0) {
            xsc_fmt_count(a, sizeof a, j->samples_done);
            xsc_fmt_count(b, sizeof b, j->samples_total);
            fprintf(fp, " (%s of %s samples)", a, b);
        }
        if (j->samples_per_second >= 0 && !xsc_job_state_final(j->state)) {
            xsc_fmt_count(c, sizeof c, j->samples_per_second);
            fprintf(fp, ", %s samples/s", c);
        }
        if (j->eta_seconds >= 0 && !xsc_job_state_final(j->state)) {
            xsc_fmt_clock(c, sizeof c, j->eta_seconds);
            fprintf(fp, ", ETA %s", c);
        }
        fputc('\n', fp);
    }
    if (j->mode[0]) {
        fprintf(fp, "  render    mode %s", j->mode);
        if (j->max_spp >= 0)
            fprintf(fp, ", max_spp %ld", j->max_spp);
        if (j->min_spp >= 0)
            fprintf(fp, ", min_spp %ld", j->min_spp);
        if (j->weights[0] >= 0)
            fprintf(fp, ", weights %g,%g", j->weights[0], j->weights[1]);
        if (j->op[0])
            fprintf(fp, ", op %s", j->op);
        if (j->width > 0 && j->height > 0)
            fprintf(fp, ", %ldx%ld", j->width, j->height);
        fputc('\n', fp);
    }
    if (j->priority != XSC_JOB_NO_PRIORITY)
        fprintf(fp, "  priority  %ld\n", j->priority);
    if (j->workers >= 0)
        fprintf(fp, "  workers   %ld (%ld restarts)\n", j->workers,
                j->worker_restarts < 0 ? 0 : j->worker_restarts);
    xsc_fmt_time(a, sizeof a, j->created);
    fprintf(fp, "  created   %s\n", a);
    if (j->started >= 0) {
        xsc_fmt_time(a, sizeof a, j->started);
        fprintf(fp, "  started   %s\n", a);
    }
    if (j->finished >= 0) {
        xsc_fmt_time(a, sizeof a, j->finished);
        fprintf(fp, "  finished  %s", a);
        if (j->started >= 0) {
            xsc_fmt_duration(b, sizeof b, j->finished - j->started);
            fprintf(fp, " (%s after it started)", b);
        }
        fputc('\n', fp);
    }
    const struct {
        const char *name;
        double v;
    } timings[] = {{"queued", j->t_queued},
                   {"prepass", j->t_prepass},
                   {"rendering", j->t_rendering},
                   {"stitching", j->t_stitching}};
    const char *sep = "  timings   ";
    for (size_t i = 0; i < sizeof timings / sizeof timings[0]; i++) {
        if (timings[i].v < 0)
            continue;
        xsc_fmt_duration(a, sizeof a, timings[i].v);
        fprintf(fp, "%s%s %s", sep, timings[i].name, a);
        sep = ", ";
    }
    if (strcmp(sep, ", ") == 0)
        fputc('\n', fp);
    if (j->error[0])
        fprintf(fp, "  error     %s\n", j->error);
}

void xsc_show_list_header(FILE *fp)
{
    fprintf(fp, "%-10s %-10s %5s %-22s %-19s %s\n", "ID", "STATE", "PRIO", "PROGRESS", "CREATED",
            "NAME");
}

void xsc_show_list_row(FILE *fp, const xsc_job_t *j)
{
    char prog[64] = "-", created[64], prio[24] = "-";
    double f = xsc_job_fraction(j);
    if (j->tiles_total >= 0)
        snprintf(prog, sizeof prog, "%ld/%ld tiles %3.0f%%", j->tiles_done < 0 ? 0 : j->tiles_done,
                 j->tiles_total, f < 0 ? 0 : 100 * f);
    else if (f >= 0)
        snprintf(prog, sizeof prog, "%.0f%%", 100 * f);
    if (j->priority != XSC_JOB_NO_PRIORITY)
        snprintf(prio, sizeof prio, "%ld", j->priority);
    xsc_fmt_time(created, sizeof created, j->created);
    fprintf(fp, "%-10s %-10s %5s %-22s %-19s %s\n", j->id, j->state, prio, prog, created, j->name);
}
