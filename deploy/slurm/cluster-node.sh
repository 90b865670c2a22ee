#!/usr/bin/env bash
# One node of cluster-up.sh, run by it inside the node's network namespace (nsenter) under
# `unshare --uts --mount --propagation private` (so nothing here is seen outside the node):
# sets the node's hostname, gives it /tmp of its own (DIR/nodes/NODE/tmp) with the shared paths
# bound back where the host has them, binds DIR/nodes/NODE on DIR/node (slurmd's pid file,
# spool and log in slurm.conf), then execs slurmd for NODE in the foreground.
#   cluster-node.sh NODE DIR SHARED SLURM_CONF     SHARED: absolute paths separated by ':'
set -euo pipefail
node=$1
dir=$2
shared=$3
conf=$4
hostname "$node"
priv="$dir/nodes/$node"
[ -d "$priv/tmp" ] || { echo "cluster-node: no $priv/tmp" >&2; exit 1; }

# The host's /tmp stays reachable through the working directory while /tmp is covered: bind it
# (by ".", not canonicalised, so the kernel resolves it from here) under the new /tmp, bind the
# shared paths that live under /tmp back from there, then let it go.
cd /tmp
mount --bind "$priv/tmp" /tmp
mkdir -p /tmp/.xs-host
mount --no-canonicalize --bind . /tmp/.xs-host
IFS=: read -r -a paths <<<"$shared"
for p in "${paths[@]}"; do
    [ -n "$p" ] || continue
    case $p in
    /tmp) echo "cluster-node: /tmp itself cannot be shared" >&2; exit 1 ;;
    /tmp/*)
        [ -d "/tmp/.xs-host/${p#/tmp/}" ] || { echo "cluster-node: shared path $p is not a folder" >&2; exit 1; }
        mkdir -p "$p"
        mount --bind "/tmp/.xs-host/${p#/tmp/}" "$p"
        ;;
    esac
done
umount -l /tmp/.xs-host
rmdir /tmp/.xs-host
cd /
mount --bind "$priv" "$dir/node"
export TMPDIR=/tmp
exec slurmd -D -f "$conf" -N "$node"
