/*
 * A test helper for the xsd integration scripts (not installed): reads one JSON document on
 * stdin and prints one field of it, so that shell tests need not start a Python for each
 * look-up (which takes a second on a machine whose cores the workers keep busy).
 *   jsontool get PATH   PATH is dot-separated keys and array indices ("tiles.3.attempts");
 *                       strings print raw, numbers as integers when whole, null as "null",
 *                       objects and arrays as compact JSON; a missing field prints nothing.
 *   jsontool set PATH JSON  prints the document with the existing field at PATH replaced by
 *                       the JSON value given (for building the scene a batch frame should
 *                       render, independently of the daemon's own expansion); exit 1 when
 *                       the field does not exist.
 * Exit status: 0, or 1 when stdin is not JSON.
 */
#include <cjson/cJSON.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int main(int argc, char **argv)
{
    bool set = argc == 4 && !strcmp(argv[1], "set");
    if (!set && (argc != 3 || strcmp(argv[1], "get"))) {
        fprintf(stderr, "usage: jsontool get PATH <JSON | jsontool set PATH VALUE <JSON\n");
        return 2;
    }
    size_t cap = 1 << 16, len = 0, n;
    char *text = malloc(cap);
    while (text && (n = fread(text + len, 1, cap - len - 1, stdin)) > 0) {
        len += n;
        if (cap - len < 2) {
            char *grown = realloc(text, cap * 2);
            if (!grown)
                break;
            text = grown;
            cap *= 2;
        }
    }
    if (!text)
        return 1;
    text[len] = 0;
    cJSON *root = cJSON_Parse(text);
    free(text);
    if (!root)
        return 1;
    cJSON *v = root, *parent = NULL;
    char *path = strdup(argv[2]), *last = NULL;
    for (char *key = strtok(path, "."); key && v; key = strtok(NULL, ".")) {
        parent = v;
        last = key;
        v = cJSON_IsArray(v) ? cJSON_GetArrayItem(v, atoi(key))
                             : cJSON_GetObjectItemCaseSensitive(v, key);
    }
    if (set) {
        cJSON *nv = cJSON_Parse(argv[3]);
        bool ok =
            v && nv &&
            (cJSON_IsArray(parent) ? cJSON_ReplaceItemInArray(parent, atoi(last), nv)
                                   : cJSON_ReplaceItemInObjectCaseSensitive(parent, last, nv));
        free(path);
        if (!ok) {
            cJSON_Delete(nv);
            cJSON_Delete(root);
            return 1;
        }
        char *s = cJSON_Print(root);
        printf("%s\n", s ? s : "");
        free(s);
        cJSON_Delete(root);
        return 0;
    }
    free(path);
    if (v) {
        if (cJSON_IsString(v))
            printf("%s\n", v->valuestring);
        else if (cJSON_IsNumber(v) && v->valuedouble == floor(v->valuedouble) &&
                 fabs(v->valuedouble) < 1e15)
            printf("%.0f\n", v->valuedouble);
        else if (cJSON_IsNumber(v))
            printf("%.17g\n", v->valuedouble);
        else {
            char *s = cJSON_PrintUnformatted(v);
            printf("%s\n", s ? s : "");
            free(s);
        }
    }
    cJSON_Delete(root);
    return 0;
}
