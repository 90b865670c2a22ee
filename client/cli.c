/*
 * xsclient's command line: the global flags, where the daemon is, the token, and dispatch to
 * a subcommand (commands.c).
 *
 * Global flags may come before the command or among its arguments (`xsclient status ID
 * --json` works), because people type them both ways. The server is, in order: --server,
 * $XSFARM_SERVER, the daemon's own default socket ($XDG_RUNTIME_DIR/xsfarm/xsd.sock, else
 * /tmp/xsfarm-$UID/xsd.sock). The token file is --token-file, else $XSFARM_TOKEN_FILE; its
 * contents, trimmed, go out as "Authorization: Bearer TOKEN" on every request.
 *
 * A Unix socket's folder must pass proto/sockdir_rule.h before anything is sent (a squatter's
 * fake daemon would get the jobs and the token): the default address gets xsd's own rule
 * (the folder itself, this user's or root's, not writable by everyone), since anyone can
 * create /tmp/xsfarm-$UID first. An address the user gave names a folder they chose to trust,
 * whoever owns it (/run/xsfarm is the xsfarm user's) and through symlinks; it is refused only
 * where anyone could swap the socket: a folder everyone may write without the sticky bit, or,
 * in a sticky one like /tmp, a socket that is not this user's or root's.
 */
#include "client/client.h"
#include "client/internal.h"
#include "proto/args.h"

#include "proto/sockdir_rule.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define DEFAULT_TIMEOUT_MS 30000
#define TOKEN_MAX 4096

void xsc_say(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fflush(stdout);
    fputs("xsclient: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

int xsc_usage_error(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("xsclient: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    return XS_EXIT_USAGE;
}

int xsc_parse_int(const char *flag, const char *s, long lo, long hi, long *out)
{
    xs_error_t err = {0};
    if (xs_args_long(flag, s, lo, hi, out, &err))
        return xsc_usage_error("%s", err.message);
    return 0;
}

int xsc_parse_doubles(const char *flag, const char *s, double *out, int n)
{
    xs_error_t err = {0};
    if (xs_args_doubles(flag, s, out, n, &err))
        return xsc_usage_error("%s", err.message);
    return 0;
}

/* ---- where the daemon is ---- */

static void default_socket(char *buf, size_t cap)
{
    const char *xdg = getenv("XDG_RUNTIME_DIR");
    if (xdg && *xdg)
        snprintf(buf, cap, "unix:%s/xsfarm/xsd.sock", xdg);
    else
        snprintf(buf, cap, "unix:/tmp/xsfarm-%u/xsd.sock", (unsigned)getuid());
}

/* Reads the token: the file's contents without surrounding white space, which must be one
 * printable word (anything else could not travel in a header). */
static int read_token(const char *file, char **out)
{
    FILE *fp = fopen(file, "r");
    if (!fp)
        return xsc_usage_error("--token-file %s: %s", file, strerror(errno));
    char buf[TOKEN_MAX + 2];
    size_t n = fread(buf, 1, sizeof buf - 1, fp);
    int rerr = ferror(fp);
    fclose(fp);
    if (rerr)
        return xsc_usage_error("--token-file %s: cannot read it", file);
    if (n > TOKEN_MAX)
        return xsc_usage_error("--token-file %s: longer than %d bytes", file, TOKEN_MAX);
    buf[n] = '\0';
    char *s = buf, *e = buf + n;
    while (*s == ' ' || *s == '\t' || *s == '\r' || *s == '\n')
        s++;
    while (e > s && (e[-1] == ' ' || e[-1] == '\t' || e[-1] == '\r' || e[-1] == '\n'))
        *--e = '\0';
    if (!*s)
        return xsc_usage_error("--token-file %s: the file is empty", file);
    for (const char *p = s; *p; p++)
        if ((unsigned char)*p < 0x21 || (unsigned char)*p == 0x7f)
            return xsc_usage_error("--token-file %s: the token must be one word of printable "
                                   "characters",
                                   file);
    size_t need = strlen(s) + sizeof "Authorization: Bearer ";
    *out = malloc(need);
    if (!*out)
        return xsc_usage_error("out of memory");
    snprintf(*out, need, "Authorization: Bearer %s", s);
    return 0;
}

static int resolve(xsc_ctx_t *ctx)
{
    char def[400];
    const char *server = ctx->server_arg, *from = "--server";
    if (!server) {
        const char *env = getenv("XSFARM_SERVER");
        if (env && *env) {
            server = env;
            from = "XSFARM_SERVER";
        }
    }
    ctx->default_target = server == NULL;
    if (!server) {
        default_socket(def, sizeof def);
        server = def;
        from = "the default socket";
    }
    const char *why = NULL;
    if (xsc_http_target_parse(server, &ctx->target, &why))
        return xsc_usage_error("%s \"%s\": %s", from, server, why);
    ctx->target.sockdir_rules = ctx->default_target ? XS_SOCKDIR_OWNED : XS_SOCKDIR_SOCKET_OWNER;

    ctx->timeout_ms = DEFAULT_TIMEOUT_MS;
    if (ctx->timeout_arg) {
        double t;
        int rc = xsc_parse_doubles("--timeout", ctx->timeout_arg, &t, 1);
        if (rc)
            return rc;
        if (t <= 0 || t > 86400)
            return xsc_usage_error("--timeout: must be in (0, 86400] seconds, got %s",
                                   ctx->timeout_arg);
        ctx->timeout_ms = t * 1000 < 1 ? 1 : (int)(t * 1000);
    }

    const char *token_file = ctx->token_file;
    if (!token_file) {
        const char *env = getenv("XSFARM_TOKEN_FILE");
        if (env && *env)
            token_file = env;
    }
    free(ctx->auth);
    ctx->auth = NULL;
    return token_file ? read_token(token_file, &ctx->auth) : 0;
}

/* ---- flags ---- */

static const char global_usage[] =
    "[--server unix:PATH | http://HOST:PORT] [--token-file F] [--json] [--timeout S]";

/* The global flags, writing into ctx; room for XSC_GLOBALS rows. */
#define XSC_GLOBALS 6
static void global_flags(xsc_ctx_t *ctx, xs_args_opt_t g[XSC_GLOBALS], bool *version)
{
    const xs_args_opt_t rows[XSC_GLOBALS] = {
        {"--server", NULL, XS_ARGS_STRING, &ctx->server_arg, 0, 0, "ADDR",
         "unix:PATH or http://HOST:PORT"},
        {"--token-file", NULL, XS_ARGS_STRING, &ctx->token_file, 0, 0, "F",
         "the file holding the bearer token"},
        {"--timeout", NULL, XS_ARGS_STRING, &ctx->timeout_arg, 0, 0, "S",
         "longest wait for the daemon, in seconds (30)"},
        {"--json", NULL, XS_ARGS_BOOL, &ctx->json, 0, 0, NULL, "print the daemon's JSON"},
        {version ? "--version" : NULL, NULL, XS_ARGS_BOOL, version, 0, 0, NULL,
         "print the version"},
        {0},
    };
    memcpy(g, rows, sizeof rows);
}

int xsc_args_parse(xsc_ctx_t *ctx, int argc, char **argv, const xs_args_opt_t *flags,
                   const char *usage, int min_pos, int max_pos, const char ***pos, int *npos)
{
    *npos = 0;
    *pos = calloc((size_t)argc + 1, sizeof **pos);
    if (!*pos)
        return xsc_usage_error("out of memory");
    xs_args_opt_t globals[XSC_GLOBALS];
    global_flags(ctx, globals, NULL);
    char prog[64];
    snprintf(prog, sizeof prog, "xsclient %s", argv[0]);
    const xs_args_spec_t spec = {.prog = prog,
                                 .synopsis = usage,
                                 .opts = flags,
                                 .more = globals,
                                 .more_title = "global flags",
                                 .max_pos = max_pos,
                                 .flags = XS_ARGS_NEGATIVE_POSITIONAL};
    xs_error_t err = {0};
    int rc = xs_args_parse(&spec, argc, argv, *pos, npos, &err);
    if (rc == XS_ARGS_HELP) {
        xs_args_help(&spec, stdout);
        return XSC_ARGS_HELP;
    }
    if (rc) {
        xsc_say("%s", err.message);
        return XS_EXIT_USAGE;
    }
    if (*npos < min_pos) {
        xsc_say("%s: missing arguments", argv[0]);
        fprintf(stderr, "usage: xsclient %s %s\n", argv[0], usage);
        return XS_EXIT_USAGE;
    }
    return resolve(ctx);
}

/* ---- dispatch ---- */

static void print_usage(FILE *fp)
{
    char def[400];
    default_socket(def, sizeof def);
    fprintf(fp, "usage: xsclient %s COMMAND ...\n\ncommands:\n", global_usage);
    for (const xsc_command_t *c = xsc_commands; c->name; c++)
        fprintf(fp, "  %-9s %s\n            %s\n", c->name, c->usage, c->help);
    fprintf(fp,
            "\n"
            "The daemon is --server, else $XSFARM_SERVER, else its default socket, now\n"
            "unix:%s. Over TCP, --token-file F (else $XSFARM_TOKEN_FILE) names\n"
            "the file holding the bearer token. --timeout S (default 30) bounds each wait\n"
            "for the daemon. Global flags may also follow the command. Nothing is sent to a\n"
            "Unix socket another user could have put there: the default's folder must be\n"
            "yours (or root's), no symlink and not writable by everyone, as xsd requires; a\n"
            "unix:PATH you give may be in anyone's folder, but not in one everyone may write\n"
            "(unless sticky, and then the socket must be yours).\n"
            "\n"
            "submit sends SCENE's JSON inline; the daemon resolves the relative file paths\n"
            "in it (meshes, grids) against its --scene-root. --scene-path REL instead\n"
            "names a scene file under that root, whose paths resolve against its folder.\n"
            "-o implies --wait. submit prints only the job id on stdout (with --json, the\n"
            "daemon's answer); progress goes to stderr.\n"
            "\n"
            "Exit codes: 0 success, 1 the job failed (or the daemon refused an operation\n"
            "on it), 2 bad usage or input, 3 the daemon could not be reached.\n",
            def + 5);
}

int xsc_main(int argc, char **argv)
{
    xsc_ctx_t ctx = {.timeout_ms = DEFAULT_TIMEOUT_MS};
    bool version = false;
    xs_args_opt_t globals[XSC_GLOBALS];
    global_flags(&ctx, globals, &version);
    /* The global flags before the command; the command and its arguments are left alone. */
    const xs_args_spec_t spec = {
        .prog = "xsclient", .opts = globals, .max_pos = -1, .flags = XS_ARGS_STOP_AT_POSITIONAL};
    const char **pos = calloc((size_t)argc + 1, sizeof *pos);
    if (!pos)
        return xsc_usage_error("out of memory");
    int npos = 0;
    xs_error_t err = {0};
    int rc = xs_args_parse(&spec, argc, argv, pos, &npos, &err);
    free(pos);
    if (rc == XS_ARGS_HELP) {
        print_usage(stdout);
        return XS_EXIT_OK;
    }
    if (rc)
        return xsc_usage_error("%s", err.message);
    if (version) {
        printf("xsclient %s\n", XSC_VERSION);
        return XS_EXIT_OK;
    }
    int i = argc - npos; /* the command's index in argv */
    if (i >= argc) {
        print_usage(stderr);
        return XS_EXIT_USAGE;
    }
    if (!strcmp(argv[i], "help")) {
        print_usage(stdout);
        return XS_EXIT_OK;
    }
    const xsc_command_t *cmd = xsc_commands;
    while (cmd->name && strcmp(cmd->name, argv[i]))
        cmd++;
    if (!cmd->name)
        return xsc_usage_error("unknown command \"%s\" (try: xsclient --help)", argv[i]);
    rc = cmd->run(&ctx, argc - i, argv + i);
    free(ctx.auth);
    fflush(stdout);
    if (ferror(stdout) && rc == XS_EXIT_OK) {
        xsc_say("cannot write to standard output");
        rc = XS_EXIT_FAILED;
    }
    return rc < 0 ? XS_EXIT_OK : rc;
}
