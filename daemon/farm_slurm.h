/*
 * The Slurm farm backend (`backend = slurm`, farm.h): `sbatch --array` with one array task
 * per tile, followed with squeue and the tile files, never `sbatch --wait`.
 *
 * The job folder lives on slurm-dir, a folder every compute node mounts at the same path
 * (daemon.c puts the job folders there). The daemon runs the prepass and the tiler itself, as
 * with the local backend; then this farm writes DIR/slurm/tiles.tsv ("N x0 y0 x1 y1" per tile)
 * and DIR/slurm/task.sh. An array's tiles are the script's arguments (`sbatch ... task.sh T0
 * T1 ...`): task I takes argument I+1 as its tile (exported as XS_TILE) and runs `xsworker
 * serve --job DIR --tile $XS_TILE --tiles DIR/slurm/tiles.tsv`: the worker's one-shot mode,
 * the same render and atomic write as the local workers, so the bits are the same. The farm
 * keeps every array's index -> tile list (squeue and the logs speak in indices). An array has
 * at most max_array tasks: slurm-max-array, lowered to Slurm's MaxArraySize (`scontrol show
 * config`, read once at start); a bigger job is cut into several arrays, the next submitted
 * once fewer than `workers` of the job's tasks are live. Each task's output goes to
 * DIR/slurm/logs/<array>_<index>.log; when the task has ended the daemon reads that file and
 * appends it to the tile's log (logs/tile-NNNN.log, GET /v1/jobs/{id}/log).
 *
 * Every Slurm job of a render job is named xs-<public id>-<hash of the jobs folder>, so the
 * farm finds its tasks (squeue --name) and cancels them (scancel --name) without keeping ids
 * on disk, and two daemons sharing a cluster never touch each other's jobs.
 *
 * The cycle, every slurm-poll seconds, one at a time: squeue (states and nodes of this job's
 * tasks), then a scandir of DIR/tiles. A tile whose file appeared is checked in the thread pool
 * (stitch.c's check: a sound EXR of its rectangle) and is done; a task that ended (final state,
 * or gone from squeue) without its file failed: its log's tail becomes the error, the node it
 * ran on is excluded for that tile's next attempt (--exclude, only while the partition keeps
 * another node; with one node the tile is resubmitted as is), and the tile is resubmitted in a
 * new array until it has failed tile_attempts times, which fails the job. Tiles waiting for
 * resubmission are grouped into one array per set of excluded nodes.
 *
 * Stop (cancel, pause, SIGTERM, a failed job) and the end of the job: once no command or disk
 * task of the farm is in flight, `scancel --name` and squeue until none of its tasks is left
 * (killed tasks show COMPLETING for up to Slurm's KillWait; scancel is repeated every 5 s, and
 * the farm gives up after 30 s with a warning), then `closed`. Start: the same scancel first, so a
 * daemon killed with -9 leaves no stale array behind once it restarts; the tiles it left are
 * checked on disk by jobs.c and the unfinished ones submitted again. The commands run as the
 * daemon's own user, never through the worker isolation wrapper (child.h). Each task gets
 * `--time = worker-start-timeout + tile-timeout` and `--cpus-per-task = slurm-cpus`; at most
 * `workers` tasks of one array run at once (`--array=...%workers`).
 */
#ifndef XS_DAEMON_FARM_SLURM_H
#define XS_DAEMON_FARM_SLURM_H

#include "daemon/farm.h"

extern const xs_farm_ops_t xs_farm_slurm_ops;

#endif
