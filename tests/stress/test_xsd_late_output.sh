#!/usr/bin/env bash
# Output that arrives after shutdown began: a worker leaves a grandchild holding its stderr,
# which writes lines once xsd, told to stop (SIGTERM), has killed the worker; daemon/child.c
# keeps reading a dead worker's pipes for a grace second. The job log must still take those
# lines (it stays alive until the loop has run dry), and xsd must
# exit 0 without touching freed memory (this script also runs under ASan+UBSan, where a
# use-after-free of the log or of the event streams ends the daemon with an error). Then a
# restart finishes the job with the same bits as `xsworker render`.
. "$(dirname "$0")/stress_lib.sh"

cat >"$TMP/late.sh" <<SH
#!/bin/sh
( while kill -0 \$\$ 2>/dev/null; do sleep 0.02; done
  for i in 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20; do
      echo "late line from a grandchild of \$\$" >&2; sleep 0.02
  done ) &
exec "$XSWORKER" "\$@"
SH
chmod 755 "$TMP/late.sh"

job='{"scene_path": "tiny.json", "render": {"mode": "gold", "max_spp": '$(light 16384 2048)'}}'
start_xsd --workers 2 --worker "$TMP/late.sh"
id=$(submit "$job")
wait_state "$id" rendering 60
sleep 0.3
stop_xsd
count fault late_output_after_sigterm 1

logs=$(ls -d "$STATE"/jobs/*/logs 2>/dev/null | head -1)
wait_until 10 grep -rqs "late line from a grandchild" "$logs"
check "the late line reached the job's logs" grep -rqs "late line from a grandchild" "$logs"

# The job resumes and ends with the right bits.
start_xsd --workers 2
wait_state "$id" done 300
reference "$ROOT/tiny.json" gold "$(light 16384 2048)" "$TMP/ref.exr"
fetch_result "$id" "$TMP/got.exr"
same_bits "$TMP/ref.exr" "$TMP/got.exr" "late-output job after restart"
stop_xsd
finish
