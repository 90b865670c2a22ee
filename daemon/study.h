/*
 * The paper's user study (section 6.2) as a kit: sessions of two-alternative forced-choice
 * trials on pairs of finished jobs (a gold render and a selective one of the same scene),
 * their answers in the daemon's database (tables study_sessions and study_trials, schema
 * version 2 of store.c), and the results of section 6.4: per scene and condition the
 * percentage correct and the one-sample chi-square against chance (stats.h).
 *
 *   POST /v1/study/sessions  {"participant": "p07", "condition": "no_reference" | "reference",
 *                             "pairs": [{"scene": "balls_a", "gold": "j-000003",
 *                                        "test": "j-000004"}, ...]}
 *       -> 201 {"session": 5, "participant", "condition", "trials": [{"seq": 0, "scene",
 *               "images": [ID, ID], "reference": GOLD_ID (reference condition only)}, ...]}
 *       The daemon randomises the trial order and which slot (first/left = 0, second/right
 *       = 1) holds the gold image, so a page cannot bias them. One trial per scene per
 *       participant: a scene named twice is refused (400), and so is a scene the participant
 *       has already answered in an earlier session (409). Both jobs of a pair must be done and of
 * one film size. POST /v1/study/answers   {"session": 5, "seq": 0, "choice": 0 | 1, "response_ms":
 * 812}
 *       -> 200 {"session", "seq", "recorded": true, "remaining": N}; a trial answers once
 *       (409 after). "no_reference" asks "which is worse?": correct when choice is the
 *       selective image's slot; "reference" asks "which is closer to the reference?":
 *       correct when choice is the gold image's slot.
 *   GET /v1/study/sessions/{n}  the session, its trials with gold_slot, choice and correct
 *   GET /v1/study/results       {"rows": [{"scene", "condition", "n", "correct", "percent",
 *                                "sd", "chi2", "p"}, ...], "answers": N}
 *   GET /v1/study/results.csv   the same rows as CSV; GET /v1/study/answers.csv every answer
 *
 * All on the loop thread's store connection: each call is one short transaction on a few rows.
 */
#ifndef XS_DAEMON_STUDY_H
#define XS_DAEMON_STUDY_H

#include <stdbool.h>

#include "proto/http.h"

struct xs_daemon;
struct xs_conn;

/* Route handlers with routes.c's signature (caps: the path's captures). */
bool xs_study_create(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                     char caps[][XS_HTTP_SEGMENT_MAX]);
bool xs_study_answer(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                     char caps[][XS_HTTP_SEGMENT_MAX]);
bool xs_study_session(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                      char caps[][XS_HTTP_SEGMENT_MAX]);
bool xs_study_results(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                      char caps[][XS_HTTP_SEGMENT_MAX]);
bool xs_study_results_csv(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                          char caps[][XS_HTTP_SEGMENT_MAX]);
bool xs_study_answers_csv(struct xs_daemon *d, struct xs_conn *c, xs_http_request_t *req,
                          char caps[][XS_HTTP_SEGMENT_MAX]);

#endif
