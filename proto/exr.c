/*
 * xs_image_t to and from OpenEXR files, through OpenEXR's C core (OpenEXRCore).
 *
 * The worker calls xs_exr_write for every finished tile and frame; the stitcher, `xsworker
 * compare` and the tests call xs_exr_read. This is the only file that sees exr_result_t: each
 * one is translated once, in exr_fail, into XS_EEXR (XS_ENOMEM, or the negative errno of a
 * failed read/write system call) with the path and the library's own message.
 *
 * We give the core our own read/write callbacks over a file descriptor we opened ourselves.
 * That keeps the file under our control (atomic temp-file-and-rename on write, errno for a
 * missing file on read) and keeps user_data ours, so the error handler can record the
 * library's message where the failing call can quote it.
 *
 * A file read from disk is untrusted: every size it declares is checked against the limits in
 * image.h before anything is allocated, and every chunk's geometry against the data window
 * before the library is allowed to decode into our arrays.
 */
#include "proto/exr.h"
#include "proto/fsutil.h"

#include <assert.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <openexr.h>

/* What the core's callbacks reach through user_data. */
typedef struct exr_stream {
    int fd;
    int64_t size;         /* reading: the file's size, for the core's offset checks */
    int io_errno;         /* errno of the first failed pread/pwrite, 0 if none */
    pthread_mutex_t lock; /* guards msg: encoding threads may report at once */
    char msg[256];        /* the last message the library reported */
} exr_stream_t;

/* Header attributes the core writes itself; an image attribute may not use these names and a
 * file's copies are not returned as image attributes. */
static const char *const reserved_attrs[] = {
    "channels",
    "compression",
    "dataWindow",
    "displayWindow",
    "lineOrder",
    "pixelAspectRatio",
    "screenWindowCenter",
    "screenWindowWidth",
    "tiles",
    "name",
    "type",
    "version",
    "chunkCount",
};

static int is_reserved_attr(const char *name)
{
    for (size_t k = 0; k < sizeof(reserved_attrs) / sizeof(reserved_attrs[0]); k++) {
        if (strcmp(name, reserved_attrs[k]) == 0)
            return 1;
    }
    return 0;
}

/* The stream of the write or read this thread is doing. The error handler finds it here
 * rather than through exr_get_user_data, which takes the context's lock: the core calls the
 * handler with that lock held when a write fails inside exr_write_header (a full disk), and
 * asking for the user data there deadlocks. */
static _Thread_local exr_stream_t *tl_stream;

static void on_exr_error(exr_const_context_t ctxt, exr_result_t code, const char *msg)
{
    (void)ctxt;
    (void)code;
    exr_stream_t *st = tl_stream;
    if (st) {
        pthread_mutex_lock(&st->lock);
        snprintf(st->msg, sizeof(st->msg), "%s", msg ? msg : "");
        pthread_mutex_unlock(&st->lock);
    }
}

static int64_t stream_read(exr_const_context_t ctxt, void *ud, void *buffer, uint64_t sz,
                           uint64_t offset, exr_stream_error_func_ptr_t error_cb)
{
    exr_stream_t *st = ud;
    uint8_t *p = buffer;
    uint64_t done = 0;
    if (offset > (uint64_t)INT64_MAX || sz > (uint64_t)INT64_MAX - offset) {
        error_cb(ctxt, EXR_ERR_READ_IO, "read beyond any file size");
        return -1;
    }
    while (done < sz) {
        ssize_t n = pread(st->fd, p + done, (size_t)(sz - done), (off_t)(offset + done));
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0) {
            if (!st->io_errno)
                st->io_errno = errno;
            error_cb(ctxt, EXR_ERR_READ_IO, "read failed: %s", strerror(errno));
            return -1;
        }
        if (n == 0)
            break; /* end of file: the core reports the short read */
        done += (uint64_t)n;
    }
    return (int64_t)done;
}

static int64_t stream_write(exr_const_context_t ctxt, void *ud, const void *buffer, uint64_t sz,
                            uint64_t offset, exr_stream_error_func_ptr_t error_cb)
{
    exr_stream_t *st = ud;
    const uint8_t *p = buffer;
    uint64_t done = 0;
    if (offset > (uint64_t)INT64_MAX || sz > (uint64_t)INT64_MAX - offset) {
        error_cb(ctxt, EXR_ERR_WRITE_IO, "write beyond any file size");
        return -1;
    }
    while (done < sz) {
        ssize_t n = pwrite(st->fd, p + done, (size_t)(sz - done), (off_t)(offset + done));
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0) {
            if (!st->io_errno)
                st->io_errno = n < 0 ? errno : EIO;
            error_cb(ctxt, EXR_ERR_WRITE_IO, "write failed: %s", strerror(st->io_errno));
            return -1;
        }
        done += (uint64_t)n;
    }
    return (int64_t)done;
}

static int64_t stream_size(exr_const_context_t ctxt, void *ud)
{
    (void)ctxt;
    const exr_stream_t *st = ud;
    return st->size;
}

/* The one translation of an exr_result_t: what we were doing, the library's message and the
 * code's name, behind the path. */
static int exr_fail(xs_error_t *err, const char *path, exr_result_t rv, const exr_stream_t *st,
                    const char *what)
{
    int code = rv == EXR_ERR_OUT_OF_MEMORY ? XS_ENOMEM : XS_EEXR;
    if (st->io_errno)
        code = -st->io_errno;
    const char *detail = st->msg[0] ? st->msg : exr_get_default_error_message(rv);
    return xs_error_set(err, code, NULL, "%s: %s: %s (%s)", path, what, detail,
                        exr_get_error_code_as_string(rv));
}

/* Runs step, naming it for the error message; jumps to the function's `done` on failure. */
#define EXR_TRY(step, call)                                                                        \
    do {                                                                                           \
        what = (step);                                                                             \
        rv = (call);                                                                               \
        if (rv != EXR_ERR_SUCCESS)                                                                 \
            goto done;                                                                             \
    } while (0)

static int needs_long_names(const xs_image_t *img)
{
    for (int c = 0; c < img->n_channels; c++) {
        if (strlen(img->names[c]) > 31)
            return 1;
    }
    for (int a = 0; a < img->n_attrs; a++) {
        if (strlen(img->attrs[a].name) > 31)
            return 1;
    }
    return 0;
}

static exr_result_t set_attr(exr_context_t ctx, int part, const xs_image_attr_t *a)
{
    switch (a->type) {
    case XS_ATTR_STRING:
        return exr_attr_set_string(ctx, part, a->name, a->s ? a->s : "");
    case XS_ATTR_DOUBLE:
        return exr_attr_set_double(ctx, part, a->name, a->d);
    case XS_ATTR_INT:
        if (a->i >= INT32_MIN && a->i <= INT32_MAX)
            return exr_attr_set_int(ctx, part, a->name, (int32_t)a->i);
        return exr_attr_set_double(ctx, part, a->name, (double)a->i);
    }
    return EXR_ERR_INVALID_ARGUMENT;
}

/* One chunk of a write: where it is, and its encoded bytes once a worker has made them. */
typedef struct enc_slot {
    exr_chunk_info_t ci;
    void *bytes;
    uint64_t size;
} enc_slot_t;

/* The chunks of one write, shared by the encoding threads. Each thread takes the next slot
 * of the current batch [next, end), encodes it with its own pipeline on the (read-only)
 * context and keeps the result. */
typedef struct enc_job {
    exr_const_context_t ctx;
    int part;
    const xs_image_t *img;
    enc_slot_t *slots;
    int n_slots;
    int end;
    atomic_int next;
    atomic_int failed;
    pthread_mutex_t lock;
    exr_result_t rv;  /* first failure, under lock */
    exr_stream_t *st; /* for the error handler of the encoding threads */
} enc_job_t;

/* Replaces the pipeline's final step: instead of writing the chunk (which must happen in
 * file order), copy it into its slot. compressed_buffer holds what goes in the file, whether
 * or not compression paid off. */
static exr_result_t keep_chunk(exr_encode_pipeline_t *pipe)
{
    enc_slot_t *slot = pipe->encoding_user_data;
    slot->bytes = malloc(pipe->compressed_bytes ? pipe->compressed_bytes : 1);
    if (!slot->bytes)
        return EXR_ERR_OUT_OF_MEMORY;
    memcpy(slot->bytes, pipe->compressed_buffer, pipe->compressed_bytes);
    slot->size = pipe->compressed_bytes;
    return EXR_ERR_SUCCESS;
}

static exr_result_t encode_slot(enc_job_t *job, enc_slot_t *slot, exr_encode_pipeline_t *pipe,
                                int *have_pipe)
{
    const xs_image_t *img = job->img;
    const int w = img->x1 - img->x0;
    int first = !*have_pipe;
    exr_result_t rv = first ? exr_encoding_initialize(job->ctx, job->part, &slot->ci, pipe)
                            : exr_encoding_update(job->ctx, job->part, &slot->ci, pipe);
    if (rv != EXR_ERR_SUCCESS)
        return rv;
    *have_pipe = 1;
    /* The core keeps channels sorted by name; each finds its plane by name. */
    assert(slot->ci.start_y >= img->y0 && slot->ci.start_y + slot->ci.height <= img->y1);
    for (int c = 0; c < pipe->channel_count; c++) {
        exr_coding_channel_info_t *ch = &pipe->channels[c];
        int k = xs_image_channel(img, ch->channel_name);
        assert(k >= 0);
        ch->user_bytes_per_element = (int16_t)sizeof(float);
        ch->user_data_type = EXR_PIXEL_FLOAT;
        ch->user_pixel_stride = (int32_t)sizeof(float);
        ch->user_line_stride = (int32_t)sizeof(float) * w;
        ch->encode_from_ptr =
            (const uint8_t *)(img->data[k] + (size_t)(slot->ci.start_y - img->y0) * (size_t)w);
    }
    if (first) {
        rv = exr_encoding_choose_default_routines(job->ctx, job->part, pipe);
        if (rv != EXR_ERR_SUCCESS)
            return rv;
    }
    /* The default step before writing waits for the previous chunk to be in the file, which
     * never happens here: chunks are kept, and written in order once their batch is done. */
    pipe->yield_until_ready_fn = NULL;
    pipe->write_fn = keep_chunk;
    pipe->encoding_user_data = slot;
    return exr_encoding_run(job->ctx, job->part, pipe);
}

static void *encode_worker(void *arg)
{
    enc_job_t *job = arg;
    exr_stream_t *prev_stream = tl_stream;
    tl_stream = job->st;
    exr_encode_pipeline_t pipe = EXR_ENCODE_PIPELINE_INITIALIZER;
    int have_pipe = 0;
    exr_result_t rv = EXR_ERR_SUCCESS;
    while (!atomic_load(&job->failed)) {
        int i = atomic_fetch_add(&job->next, 1);
        if (i >= job->end)
            break;
        rv = encode_slot(job, &job->slots[i], &pipe, &have_pipe);
        if (rv != EXR_ERR_SUCCESS)
            break;
    }
    if (have_pipe)
        exr_encoding_destroy(job->ctx, &pipe);
    if (rv != EXR_ERR_SUCCESS) {
        atomic_store(&job->failed, 1);
        pthread_mutex_lock(&job->lock);
        if (job->rv == EXR_ERR_SUCCESS)
            job->rv = rv;
        pthread_mutex_unlock(&job->lock);
    }
    tl_stream = prev_stream;
    return NULL;
}

/* Compressing is most of the cost of a write, so a frame's chunks are encoded on a few
 * threads; a tile of a few chunks is not worth a thread. Encoded chunks wait in memory until
 * they can be written in order, so a big frame goes in batches to bound that memory. */
#define ENC_MAX_THREADS 8
#define ENC_CHUNKS_PER_THREAD 4
#define ENC_BATCH 32

/* Encodes slots [first, end) on up to ENC_MAX_THREADS threads, the caller's included. */
static exr_result_t encode_batch(enc_job_t *job, int first, int end)
{
    atomic_store(&job->next, first);
    job->end = end;
    long cpus = sysconf(_SC_NPROCESSORS_ONLN);
    int n = (end - first) / ENC_CHUNKS_PER_THREAD;
    if (cpus > 0 && n > cpus)
        n = (int)cpus;
    if (n > ENC_MAX_THREADS)
        n = ENC_MAX_THREADS;
    pthread_t threads[ENC_MAX_THREADS];
    int started = 0;
    /* A thread that cannot be started only makes the write slower: the queue is shared. */
    while (started + 1 < n && pthread_create(&threads[started], NULL, encode_worker, job) == 0)
        started++;
    encode_worker(job);
    for (int t = 0; t < started; t++)
        pthread_join(threads[t], NULL);
    return job->rv;
}

/* Encodes img into the stream st->fd; the caller owns the file. */
static int exr_encode(exr_stream_t *st, const char *path, const xs_image_t *img, xs_error_t *err)
{
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = on_exr_error;
    init.user_data = st;
    init.write_fn = stream_write;

    exr_context_t ctx = NULL;
    enc_job_t job = {.lock = PTHREAD_MUTEX_INITIALIZER, .st = st};
    int part = 0;
    const char *what = "";
    exr_result_t rv;
    exr_stream_t *prev_stream = tl_stream;
    tl_stream = st;

    EXR_TRY("starting", exr_start_write(&ctx, path, EXR_WRITE_FILE_DIRECTLY, &init));
    if (needs_long_names(img))
        EXR_TRY("enabling long names", exr_set_longname_support(ctx, 1));
    EXR_TRY("adding the part", exr_add_part(ctx, NULL, EXR_STORAGE_SCANLINE, &part));

    /* EXR boxes are inclusive; ours are half-open. */
    exr_attr_box2i_t display, data;
    display.min.x = 0;
    display.min.y = 0;
    display.max.x = img->width - 1;
    display.max.y = img->height - 1;
    data.min.x = img->x0;
    data.min.y = img->y0;
    data.max.x = img->x1 - 1;
    data.max.y = img->y1 - 1;
    exr_attr_v2f_t center;
    center.x = 0.0f;
    center.y = 0.0f;
    EXR_TRY("setting the header",
            exr_initialize_required_attr(ctx, part, &display, &data, 1.0f, &center, 1.0f,
                                         EXR_LINEORDER_INCREASING_Y, EXR_COMPRESSION_ZIP));
    for (int c = 0; c < img->n_channels; c++) {
        EXR_TRY("adding a channel", exr_add_channel(ctx, part, img->names[c], EXR_PIXEL_FLOAT,
                                                    EXR_PERCEPTUALLY_LOGARITHMIC, 1, 1));
    }
    for (int a = 0; a < img->n_attrs; a++)
        EXR_TRY("setting an attribute", set_attr(ctx, part, &img->attrs[a]));
    EXR_TRY("writing the header", exr_write_header(ctx));

    int32_t lines = 0;
    EXR_TRY("sizing chunks", exr_get_scanlines_per_chunk(ctx, part, &lines));
    if (lines < 1) {
        rv = EXR_ERR_UNKNOWN;
        goto done;
    }
    job.ctx = ctx;
    job.part = part;
    job.img = img;
    job.n_slots = (img->y1 - img->y0 + lines - 1) / lines;
    job.slots = calloc((size_t)job.n_slots, sizeof(*job.slots));
    if (!job.slots) {
        rv = EXR_ERR_OUT_OF_MEMORY;
        goto done;
    }
    for (int i = 0; i < job.n_slots; i++) {
        EXR_TRY("preparing a chunk",
                exr_write_scanline_chunk_info(ctx, part, img->y0 + i * lines, &job.slots[i].ci));
    }
    for (int first = 0; first < job.n_slots; first += ENC_BATCH) {
        int end = first + ENC_BATCH < job.n_slots ? first + ENC_BATCH : job.n_slots;
        EXR_TRY("encoding", encode_batch(&job, first, end));
        /* Increasing-y files take their chunks in order. */
        for (int i = first; i < end; i++) {
            enc_slot_t *slot = &job.slots[i];
            EXR_TRY("writing a chunk",
                    exr_write_scanline_chunk(ctx, part, slot->ci.start_y, slot->bytes, slot->size));
            free(slot->bytes);
            slot->bytes = NULL;
        }
    }
    /* Finishing writes the chunk offset table, so its result counts. */
    EXR_TRY("finishing", exr_finish(&ctx));

done:
    if (ctx)
        exr_finish(&ctx);
    for (int i = 0; job.slots && i < job.n_slots; i++)
        free(job.slots[i].bytes);
    free(job.slots);
    pthread_mutex_destroy(&job.lock);
    tl_stream = prev_stream;
    return rv == EXR_ERR_SUCCESS ? 0 : exr_fail(err, path, rv, st, what);
}

int xs_exr_write(const char *path, const xs_image_t *img, xs_error_t *err)
{
    if (img->n_channels < 1)
        return xs_error_set(err, XS_EINVALID_FIELD, NULL, "%s: an EXR needs a channel", path);
    for (int a = 0; a < img->n_attrs; a++) {
        if (is_reserved_attr(img->attrs[a].name))
            return xs_error_set(err, XS_EINVALID_FIELD, NULL,
                                "%s: attribute name \"%s\" is reserved by OpenEXR", path,
                                img->attrs[a].name);
    }

    xs_atomic_t out;
    int rc = xs_atomic_open(&out, path, 0644, err);
    if (rc < 0)
        return rc;
    exr_stream_t st = {.fd = out.fd, .lock = PTHREAD_MUTEX_INITIALIZER};
    if ((rc = exr_encode(&st, path, img, err)) < 0) {
        xs_atomic_abort(&out);
        return rc;
    }
    return xs_atomic_commit(&out, err);
}

/* Copies the file's plain-valued attributes (string, int, double, float) into img. */
static int read_attrs(exr_context_t ctx, xs_image_t *img, const char *path, xs_error_t *err)
{
    int32_t count = 0;
    if (exr_get_attribute_count(ctx, 0, &count) != EXR_ERR_SUCCESS)
        return 0;
    for (int32_t k = 0; k < count && img->n_attrs < XS_IMAGE_MAX_ATTRS; k++) {
        const exr_attribute_t *a = NULL;
        if (exr_get_attribute_by_index(ctx, 0, EXR_ATTR_LIST_FILE_ORDER, k, &a) != 0 || !a ||
            !a->name)
            continue;
        if (is_reserved_attr(a->name) || strlen(a->name) >= XS_IMAGE_NAME_MAX)
            continue;
        int rc = 0;
        switch (a->type) {
        case EXR_ATTR_STRING: {
            /* The stored length is authoritative; copy so the value is NUL-terminated. */
            int32_t len = a->string && a->string->str ? a->string->length : 0;
            char *s = malloc((size_t)(len > 0 ? len : 0) + 1);
            if (!s)
                return xs_error_set(err, XS_ENOMEM, NULL, "%s: out of memory", path);
            if (len > 0)
                memcpy(s, a->string->str, (size_t)len);
            s[len > 0 ? len : 0] = '\0';
            rc = xs_image_set_attr_string(img, a->name, s);
            free(s);
            break;
        }
        case EXR_ATTR_INT:
            rc = xs_image_set_attr_int(img, a->name, a->i);
            break;
        case EXR_ATTR_DOUBLE:
            rc = xs_image_set_attr_double(img, a->name, a->d);
            break;
        case EXR_ATTR_FLOAT:
            rc = xs_image_set_attr_double(img, a->name, (double)a->f);
            break;
        default:
            break;
        }
        if (rc < 0)
            return xs_error_set(err, rc, NULL, "%s: attribute \"%s\": %s", path, a->name,
                                xs_strerror(rc));
    }
    return 0;
}

/* Decodes one chunk whose top-left pixel is (px, py) relative to img's data window. */
static exr_result_t decode_chunk(exr_context_t ctx, const exr_chunk_info_t *ci, xs_image_t *img,
                                 int px, int py, exr_decode_pipeline_t *dec, int *have_dec)
{
    exr_result_t rv;
    int first = !*have_dec;
    if (first) {
        rv = exr_decoding_initialize(ctx, 0, ci, dec);
        if (rv != EXR_ERR_SUCCESS)
            return rv;
        *have_dec = 1;
    } else {
        rv = exr_decoding_update(ctx, 0, ci, dec);
        if (rv != EXR_ERR_SUCCESS)
            return rv;
    }
    const int w = img->x1 - img->x0;
    for (int c = 0; c < dec->channel_count; c++) {
        exr_coding_channel_info_t *ch = &dec->channels[c];
        int k = xs_image_channel(img, ch->channel_name);
        if (k < 0 || ch->width != ci->width || ch->height != ci->height)
            return EXR_ERR_CORRUPT_CHUNK;
        ch->user_bytes_per_element = (int16_t)sizeof(float);
        ch->user_data_type = EXR_PIXEL_FLOAT;
        ch->user_pixel_stride = (int32_t)sizeof(float);
        ch->user_line_stride = (int32_t)sizeof(float) * w;
        ch->decode_to_ptr = (uint8_t *)(img->data[k] + (size_t)py * (size_t)w + (size_t)px);
    }
    if (first) {
        rv = exr_decoding_choose_default_routines(ctx, 0, dec);
        if (rv != EXR_ERR_SUCCESS)
            return rv;
    }
    return exr_decoding_run(ctx, 0, dec);
}

/* A chunk must lie inside the data window, or decoding it would write outside our arrays. */
static int chunk_fits(const exr_chunk_info_t *ci, const xs_image_t *img, int64_t px, int64_t py)
{
    return ci->width >= 1 && ci->height >= 1 && px >= 0 && py >= 0 &&
           px + ci->width <= img->x1 - img->x0 && py + ci->height <= img->y1 - img->y0;
}

static int exr_decode_body(exr_stream_t *st, const char *path, xs_image_t **out, xs_error_t *err)
{
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = on_exr_error;
    init.user_data = st;
    init.read_fn = stream_read;
    init.size_fn = stream_size;
    /* A damaged offset table is an error, not an invitation to scan the file for chunks.
     * max_image_width/height stay unset: the core would refuse big windows with a generic
     * error before our own checks could answer XS_ETOO_LARGE. */
    init.flags = EXR_CONTEXT_FLAG_DISABLE_CHUNK_RECONSTRUCTION;

    exr_context_t ctx = NULL;
    exr_decode_pipeline_t dec = EXR_DECODE_PIPELINE_INITIALIZER;
    int have_dec = 0;
    xs_image_t *img = NULL;
    const char *what = "";
    exr_result_t rv = EXR_ERR_SUCCESS;
    int rc = 0;

    EXR_TRY("reading the header", exr_start_read(&ctx, path, &init));

    int parts = 0;
    exr_storage_t storage;
    EXR_TRY("counting parts", exr_get_count(ctx, &parts));
    if (parts < 1) {
        rc = xs_error_set(err, XS_EBAD_FILE, NULL, "%s: the file has no parts", path);
        goto done;
    }
    EXR_TRY("reading the storage type", exr_get_storage(ctx, 0, &storage));
    if (storage != EXR_STORAGE_SCANLINE && storage != EXR_STORAGE_TILED) {
        rc = xs_error_set(err, XS_EUNSUPPORTED, NULL, "%s: deep images are not supported", path);
        goto done;
    }

    exr_attr_box2i_t disp, dw;
    EXR_TRY("reading the display window", exr_get_display_window(ctx, 0, &disp));
    EXR_TRY("reading the data window", exr_get_data_window(ctx, 0, &dw));
    int64_t dw_w = (int64_t)dw.max.x - dw.min.x + 1, dw_h = (int64_t)dw.max.y - dw.min.y + 1;
    int64_t disp_w = (int64_t)disp.max.x - disp.min.x + 1;
    int64_t disp_h = (int64_t)disp.max.y - disp.min.y + 1;
    if (dw_w < 1 || dw_h < 1 || disp_w < 1 || disp_h < 1) {
        rc = xs_error_set(err, XS_EBAD_FILE, NULL, "%s: empty data or display window", path);
        goto done;
    }
    if ((uint64_t)dw_w * (uint64_t)dw_h > XS_IMAGE_MAX_FILE_PIXELS) {
        rc = xs_error_set(err, XS_ETOO_LARGE, NULL,
                          "%s: data window of %lldx%lld pixels exceeds %zu pixels", path,
                          (long long)dw_w, (long long)dw_h, XS_IMAGE_MAX_FILE_PIXELS);
        goto done;
    }
    if (disp_w > XS_IMAGE_MAX_DIM || disp_h > XS_IMAGE_MAX_DIM) {
        rc = xs_error_set(err, XS_ETOO_LARGE, NULL,
                          "%s: display window of %lldx%lld exceeds %d on a side", path,
                          (long long)disp_w, (long long)disp_h, XS_IMAGE_MAX_DIM);
        goto done;
    }
    /* Our images put the display window's corner at the origin. */
    int64_t x0 = (int64_t)dw.min.x - disp.min.x, y0 = (int64_t)dw.min.y - disp.min.y;
    if (x0 < 0 || y0 < 0 || x0 + dw_w > disp_w || y0 + dw_h > disp_h) {
        rc = xs_error_set(err, XS_EUNSUPPORTED, NULL,
                          "%s: data window is not inside the display window", path);
        goto done;
    }

    const exr_attr_chlist_t *chl = NULL;
    EXR_TRY("reading the channel list", exr_get_channels(ctx, 0, &chl));
    if (!chl || chl->num_channels < 1) {
        rc = xs_error_set(err, XS_EBAD_FILE, NULL, "%s: the image has no channels", path);
        goto done;
    }
    if (chl->num_channels > XS_IMAGE_MAX_CHANNELS) {
        rc = xs_error_set(err, XS_ETOO_LARGE, NULL, "%s: %d channels exceed %d", path,
                          chl->num_channels, XS_IMAGE_MAX_CHANNELS);
        goto done;
    }

    /* An allocation bomb guard: no compression OpenEXR has expands data by more than about
     * a thousand to one (deflate's limit is 1032:1), so a decoded image larger than that
     * multiple of the file, plus slack for tiny files, cannot be a real file's content and is
     * refused before anything is allocated for it. */
    uint64_t decoded = (uint64_t)dw_w * (uint64_t)dw_h * (uint64_t)chl->num_channels * 4u;
    uint64_t allowed =
        (uint64_t)(st->size > 0 ? st->size : 0) * XS_EXR_MAX_EXPANSION + XS_EXR_EXPANSION_SLACK;
    if (decoded > allowed) {
        rc = xs_error_set(err, XS_ETOO_LARGE, NULL,
                          "%s: a %lldx%lld image with %d channels (%llu bytes decoded) cannot "
                          "come from a %lld-byte file",
                          path, (long long)dw_w, (long long)dw_h, chl->num_channels,
                          (unsigned long long)decoded, (long long)st->size);
        goto done;
    }
    rc = xs_image_new((int)disp_w, (int)disp_h, (int)x0, (int)y0, (int)(x0 + dw_w),
                      (int)(y0 + dw_h), &img);
    if (rc < 0) {
        rc = xs_error_set(err, rc, NULL, "%s: %s", path, xs_strerror(rc));
        goto done;
    }
    for (int c = 0; c < chl->num_channels; c++) {
        const exr_attr_chlist_entry_t *e = &chl->entries[c];
        const char *name = e->name.str ? e->name.str : "";
        if (e->x_sampling != 1 || e->y_sampling != 1) {
            rc = xs_error_set(err, XS_EUNSUPPORTED, NULL, "%s: channel \"%s\" is subsampled", path,
                              name);
            goto done;
        }
        if (e->pixel_type != EXR_PIXEL_UINT && e->pixel_type != EXR_PIXEL_HALF &&
            e->pixel_type != EXR_PIXEL_FLOAT) {
            rc = xs_error_set(err, XS_EBAD_FILE, NULL, "%s: channel \"%s\" has an unknown type",
                              path, name);
            goto done;
        }
        rc = xs_image_add_channel(img, name);
        if (rc < 0) {
            rc = xs_error_set(err, rc, NULL, "%s: channel \"%s\": %s", path, name, xs_strerror(rc));
            goto done;
        }
        rc = 0;
    }
    rc = read_attrs(ctx, img, path, err);
    if (rc < 0)
        goto done;

    if (storage == EXR_STORAGE_SCANLINE) {
        int32_t lines = 0;
        EXR_TRY("sizing chunks", exr_get_scanlines_per_chunk(ctx, 0, &lines));
        if (lines < 1) {
            rv = EXR_ERR_CORRUPT_CHUNK;
            goto done;
        }
        for (int64_t y = dw.min.y; y <= dw.max.y; y += lines) {
            exr_chunk_info_t ci;
            EXR_TRY("locating a chunk", exr_read_scanline_chunk_info(ctx, 0, (int)y, &ci));
            int64_t py = (int64_t)ci.start_y - dw.min.y;
            what = "decoding a chunk";
            if (!chunk_fits(&ci, img, 0, py) || ci.width != dw_w) {
                rv = EXR_ERR_CORRUPT_CHUNK;
                goto done;
            }
            EXR_TRY(what, decode_chunk(ctx, &ci, img, 0, (int)py, &dec, &have_dec));
        }
    } else {
        uint32_t tw = 0, th = 0;
        exr_tile_level_mode_t levels;
        exr_tile_round_mode_t round;
        EXR_TRY("reading the tile size",
                exr_get_tile_descriptor(ctx, 0, &tw, &th, &levels, &round));
        if (tw < 1 || th < 1) {
            rv = EXR_ERR_INVALID_ATTR;
            goto done;
        }
        /* Mip- and rip-mapped files: level (0, 0) is the full-resolution image. */
        int64_t nx = (dw_w + tw - 1) / tw, ny = (dw_h + th - 1) / th;
        for (int64_t ty = 0; ty < ny; ty++) {
            for (int64_t tx = 0; tx < nx; tx++) {
                exr_chunk_info_t ci;
                EXR_TRY("locating a tile",
                        exr_read_tile_chunk_info(ctx, 0, (int)tx, (int)ty, 0, 0, &ci));
                int64_t px = tx * tw, py = ty * th;
                what = "decoding a tile";
                if (!chunk_fits(&ci, img, px, py)) {
                    rv = EXR_ERR_CORRUPT_CHUNK;
                    goto done;
                }
                EXR_TRY(what, decode_chunk(ctx, &ci, img, (int)px, (int)py, &dec, &have_dec));
            }
        }
    }

done:
    if (have_dec)
        exr_decoding_destroy(ctx, &dec);
    if (ctx)
        exr_finish(&ctx);
    if (rv != EXR_ERR_SUCCESS)
        rc = exr_fail(err, path, rv, st, what);
    if (rc < 0) {
        xs_image_free(img);
        return rc;
    }
    *out = img;
    return 0;
}

/* exr_decode_body with this thread's stream set for the error handler. */
static int exr_decode(exr_stream_t *st, const char *path, xs_image_t **out, xs_error_t *err)
{
    exr_stream_t *prev_stream = tl_stream;
    tl_stream = st;
    int rc = exr_decode_body(st, path, out, err);
    tl_stream = prev_stream;
    return rc;
}

int xs_exr_read(const char *path, xs_image_t **out, xs_error_t *err)
{
    *out = NULL;
    exr_stream_t st = {.fd = -1, .lock = PTHREAD_MUTEX_INITIALIZER};
    st.fd = open(path, O_RDONLY | O_CLOEXEC);
    if (st.fd < 0)
        return xs_errno_fail(err, path, "cannot open", errno);
    struct stat sb;
    if (fstat(st.fd, &sb) < 0) {
        int rc = xs_errno_fail(err, path, "stat", errno);
        close(st.fd);
        return rc;
    }
    if (!S_ISREG(sb.st_mode)) {
        close(st.fd);
        return xs_error_set(err, XS_EBAD_FILE, NULL, "%s: not a regular file", path);
    }
    st.size = (int64_t)sb.st_size;
    int rc = exr_decode(&st, path, out, err);
    close(st.fd);
    return rc;
}
