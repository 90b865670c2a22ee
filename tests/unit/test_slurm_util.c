/* The Slurm backend's pure helpers: squeue lines, task sets, states, quoting. */
#include "daemon/slurm_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "tests/unit/xs_test.h"

/* Reads "Max NAME  soft  hard  units" of /proc/self/limits as printed by a child. */
static void limits_of(const char *text, const char *name, char *soft, char *hard)
{
    soft[0] = hard[0] = 0;
    const char *p = strstr(text, name);
    if (p)
        sscanf(p + strlen(name), " %31s %31s", soft, hard);
}

/* One limit as the child printed it: soft and hard values. */
static void check_limit(const char *text, const char *name, const char *soft, const char *hard)
{
    char got_soft[32], got_hard[32];
    limits_of(text, name, got_soft, got_hard);
    XS_CHECK_STR(got_soft, soft);
    XS_CHECK_STR(got_hard, hard);
}

/* The task script's limits as its worker sees them: the script runs under /bin/sh with a
 * "worker" that prints its own /proc/self/limits. */
static void test_task_limits(void)
{
    char dir[] = "/tmp/xs-test-lim-XXXXXX";
    if (!mkdtemp(dir)) {
        XS_CHECK(!"mkdtemp");
        return;
    }
    char worker[256], task[256];
    snprintf(worker, sizeof worker, "%s/worker.sh", dir);
    snprintf(task, sizeof task, "%s/task.sh", dir);
    FILE *w = fopen(worker, "w");
    XS_CHECK(w != NULL);
    if (!w)
        return;
    fputs("#!/bin/sh\ncat /proc/self/limits\ntrap -p XFSZ 2>/dev/null\n", w);
    fclose(w);
    chmod(worker, 0755);
    xs_slurm_limits_t lim = {
        .as_bytes = (size_t)3 << 30, .fsize_bytes = 5u << 20, .cpu_seconds = 600.7, .nofile = 77};
    char *script = xs_slurm_task_script(worker, "/j", "/s", 1, "j", &lim);
    XS_CHECK(script != NULL);
    FILE *t = script ? fopen(task, "w") : NULL;
    if (t) {
        fputs(script, t);
        fclose(t);
        char cmd[600], out[8192] = "";
        snprintf(cmd, sizeof cmd, "SLURM_ARRAY_TASK_ID=0 sh %s 4", task);
        FILE *p = popen(cmd, "r");
        size_t got = p ? fread(out, 1, sizeof out - 1, p) : 0;
        out[got] = 0;
        if (p)
            pclose(p);
        check_limit(out, "Max address space", "3221225472", "3221225472");
        check_limit(out, "Max cpu time", "600", "605");
        check_limit(out, "Max open files", "77", "77");
        check_limit(out, "Max file size", "5242880", "5242880");
        check_limit(out, "Max core file size", "0", "0");
        if (!strstr(out, "Max address space"))
            fprintf(stderr, "the task printed: %s\n", out);
    }
    free(script);
    /* No limits given: only the core size, and the worker line is unchanged. */
    script = xs_slurm_task_script("w", "/j", "/s", 1, "j", NULL);
    XS_CHECK(script && !strstr(script, "ulimit -v") && strstr(script, "ulimit -c 0"));
    free(script);
    unlink(task);
    unlink(worker);
    rmdir(dir);
}

int main(void)
{
    xs_slurm_rec_t r;
    XS_CHECK_INT(xs_slurm_parse_squeue("12|4-5%4|PENDING|\n", &r), 0);
    XS_CHECK_INT(r.array, 12);
    XS_CHECK_STR(r.tasks, "4-5");
    XS_CHECK_STR(r.state, "PENDING");
    XS_CHECK_STR(r.node, "");
    XS_CHECK(xs_slurm_tasks_contain(r.tasks, 4));
    XS_CHECK(xs_slurm_tasks_contain(r.tasks, 5));
    XS_CHECK(!xs_slurm_tasks_contain(r.tasks, 6));
    XS_CHECK_INT(xs_slurm_parse_squeue("7|3|FAILED|node17", &r), 0);
    XS_CHECK_STR(r.node, "node17");
    XS_CHECK(!xs_slurm_state_active(r.state));
    XS_CHECK_INT(xs_slurm_parse_squeue("7|[1,3-5]|PENDING|", &r), 0);
    XS_CHECK(xs_slurm_tasks_contain(r.tasks, 1) && xs_slurm_tasks_contain(r.tasks, 4));
    XS_CHECK(!xs_slurm_tasks_contain(r.tasks, 2));
    XS_CHECK(xs_slurm_tasks_contain("0-15:4", 8) && !xs_slurm_tasks_contain("0-15:4", 9));
    XS_CHECK_INT(xs_slurm_parse_squeue("garbage", &r), -1);
    XS_CHECK_INT(xs_slurm_parse_squeue("x|1|RUNNING|n", &r), -1);
    XS_CHECK_INT(xs_slurm_parse_squeue("1|1||n", &r), -1);

    XS_CHECK(xs_slurm_state_active("RUNNING"));
    XS_CHECK(xs_slurm_state_active("PENDING"));
    XS_CHECK(xs_slurm_state_active("COMPLETING"));
    XS_CHECK(xs_slurm_state_active("SOMETHING_NEW"));
    XS_CHECK(!xs_slurm_state_active("COMPLETED"));
    XS_CHECK(!xs_slurm_state_active("CANCELLED"));
    XS_CHECK(!xs_slurm_state_active("TIMEOUT"));
    XS_CHECK(!xs_slurm_state_active("OUT_OF_MEMORY"));

    xs_buf_t q = XS_BUF_INIT;
    XS_CHECK_INT(xs_slurm_shell_quote("/a b/it's", &q), 0);
    XS_CHECK_STR(q.data, "'/a b/it'\\''s'");
    xs_buf_free(&q);

    char **v;
    XS_CHECK_INT(xs_slurm_split_args("  --mem=1G\t--qos=low ", &v), 2);
    XS_CHECK_STR(v[0], "--mem=1G");
    XS_CHECK_STR(v[1], "--qos=low");
    XS_CHECK(v[2] == NULL);
    xs_slurm_free_args(v);
    XS_CHECK_INT(xs_slurm_split_args(NULL, &v), 0);
    XS_CHECK(v && v[0] == NULL);
    xs_slurm_free_args(v);

    char list[16] = "";
    XS_CHECK_INT(xs_slurm_add_node(list, sizeof list, "n1"), 1);
    XS_CHECK_INT(xs_slurm_add_node(list, sizeof list, "n1"), 0);
    XS_CHECK_INT(xs_slurm_add_node(list, sizeof list, "n"), 1); /* a prefix is another node */
    XS_CHECK_INT(xs_slurm_add_node(list, sizeof list, ""), 0);
    XS_CHECK_STR(list, "n1,n");
    XS_CHECK_INT(xs_slurm_add_node(list, sizeof list, "a-very-long-node"), 0); /* no room */
    XS_CHECK_STR(list, "n1,n");

    char tail[64];
    const char *log = "line one\nline two\nlast line\n\n";
    xs_slurm_log_tail(log, strlen(log), 20, tail, sizeof tail);
    XS_CHECK_STR(tail, "line two | last line"); /* from a line start, trailing newlines cut */
    xs_slurm_log_tail(log, strlen(log), 1000, tail, sizeof tail);
    XS_CHECK_STR(tail, "line one | line two | last line");
    xs_slurm_log_tail("", 0, 100, tail, sizeof tail);
    XS_CHECK_STR(tail, "");
    xs_slurm_log_tail(log, strlen(log), 1000, tail, 10); /* bounded by the output size */
    XS_CHECK(strlen(tail) < 10);

    XS_CHECK(xs_slurm_hash("/a/jobs") != xs_slurm_hash("/b/jobs"));
    XS_CHECK_INT(xs_slurm_hash(""), 2166136261u);

    char *script = xs_slurm_task_script("/opt/xs worker", "/shared/j-1", "/scenes", 2, "j-1", NULL);
    XS_CHECK(script && strstr(script, "#!/bin/sh\n") == script);
    XS_CHECK(script && strstr(script, "exec '/opt/xs worker' 'serve' '--job' '/shared/j-1' "
                                      "'--scene-root' '/scenes' '--threads' '2' '--tiles' "
                                      "'/shared/j-1/slurm/tiles.tsv' --tile "
                                      "\"$XS_TILE\"\n"));
    free(script);
    /* The script itself under /bin/sh, with echo as the worker: task I gets argument I+1. */
    char path[] = "/tmp/xs-test-task-XXXXXX";
    int fd = mkstemp(path);
    script = xs_slurm_task_script("echo", "/j", "/s", 1, "j", NULL);
    XS_CHECK(fd >= 0 && script);
    if (fd >= 0 && script) {
        XS_CHECK(write(fd, script, strlen(script)) == (ssize_t)strlen(script));
        close(fd);
        const char *runs[][2] = {{"0", "serve --job /j --scene-root /s --threads 1 --tiles "
                                       "/j/slurm/tiles.tsv --tile 5\nrc 0\n"},
                                 {"2", "serve --job /j --scene-root /s --threads 1 --tiles "
                                       "/j/slurm/tiles.tsv --tile 11\nrc 0\n"},
                                 {"3", "rc 2\n"},
                                 {"", "rc 2\n"}};
        for (size_t i = 0; i < sizeof runs / sizeof *runs; i++) {
            char cmd[200], out[300] = "";
            snprintf(cmd, sizeof cmd,
                     "SLURM_ARRAY_TASK_ID=%s sh %s 5 9 11 2>/dev/null; echo \"rc $?\"", runs[i][0],
                     path);
            FILE *p = popen(cmd, "r");
            size_t got = p ? fread(out, 1, sizeof out - 1, p) : 0;
            out[got] = 0;
            if (p)
                pclose(p);
            XS_CHECK_STR(out, runs[i][1]);
        }
        unlink(path);
    }
    free(script);
    test_task_limits();
    int rects[2][4] = {{0, 0, 16, 8}, {16, 0, 32, 8}};
    char *table = xs_slurm_tiles_table((const int(*)[4])rects, 2);
    XS_CHECK_STR(table, "# tile x0 y0 x1 y1 (written by xsd)\n0 0 0 16 8\n1 16 0 32 8\n");
    free(table);
    XS_CHECK_INT(xs_slurm_parse_max_array("Configuration data as of x\nMaxArraySize            = "
                                          "1001\nMaxJobCount = 10000\n"),
                 1001);
    XS_CHECK_INT(xs_slurm_parse_max_array("MaxArraySize=4"), 4);
    XS_CHECK_INT(xs_slurm_parse_max_array("MaxArraySizeX = 4\nMaxJobCount = 9\n"), -1);
    XS_CHECK_INT(xs_slurm_parse_max_array("MaxArraySize = lots\n"), -1);
    XS_CHECK_INT(xs_slurm_parse_max_array(""), -1);
    return xs_test_finish();
}
