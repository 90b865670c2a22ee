/*
 * Parsing the assignment lines of `xsworker serve` (serve_proto.h). The line is untrusted in
 * the sense that a broken daemon or a person typing at the worker may send anything: every
 * number is range checked before it becomes an int, so no input reaches an undefined
 * conversion, and a refused line changes nothing but the outputs.
 */
#include "worker/serve_proto.h"

#include <cjson/cJSON.h>

int xs_serve_parse_assignment(const char *line, int *tile, int rect[4], int *attempt)
{
    cJSON *j = cJSON_Parse(line);
    if (!j)
        return -1;
    int rc = -1;
    const cJSON *t = cJSON_GetObjectItemCaseSensitive(j, "tile");
    const cJSON *r = cJSON_GetObjectItemCaseSensitive(j, "rect");
    const cJSON *a = cJSON_GetObjectItemCaseSensitive(j, "attempt");
    if (cJSON_IsNumber(t) && t->valuedouble >= 0 && t->valuedouble < 1e7 && cJSON_IsArray(r) &&
        cJSON_GetArraySize(r) == 4) {
        *tile = (int)t->valuedouble;
        rc = 0;
        /* Range checked like the others: converting a double outside int's range is undefined
         * behaviour (the fuzzer's first find: "attempt":2e61). */
        if (!cJSON_IsNumber(a))
            *attempt = 1;
        else if (a->valuedouble >= 0 && a->valuedouble <= 1e6)
            *attempt = (int)a->valuedouble;
        else
            rc = -1;
        for (int i = 0; i < 4; i++) {
            const cJSON *e = cJSON_GetArrayItem(r, i);
            if (!cJSON_IsNumber(e) || e->valuedouble < 0 || e->valuedouble > 1e6)
                rc = -1;
            else
                rect[i] = (int)e->valuedouble;
        }
    }
    cJSON_Delete(j);
    return rc;
}
