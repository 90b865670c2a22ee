#!/usr/bin/env bash
# Damaged tile files at restart: xsd is killed with SIGKILL while a job renders; while it is
# down, three finished tiles are damaged in three ways: one byte of a header attribute that
# EXR validation accepts (pixelAspectRatio), 8 bytes in the middle of the file, and the file
# cut in half. The new daemon must find all three unsound (their checksums, proto/tilesum.h),
# render them again (two attempt headers in their logs) and never stitch them: the result is
# bit-identical to `xsworker render`, and the untouched tiles are kept (one attempt each).
. "$(dirname "$0")/stress_lib.sh"

sed 's/"width": 16, "height": 12/"width": 48, "height": 32/' "$ROOT/tiny.json" >"$ROOT/small.json"
spp=$(light 1024 128)
reference "$ROOT/small.json" gold "$spp" "$TMP/ref.exr"
start_xsd --workers 2 --lag-ms 0
id=$(submit '{"scene_path": "small.json", "render": {"mode": "gold", "max_spp": '"$spp"'}}')
four_done() {
    local n
    n=$(api GET "/v1/jobs/$id" | jget tiles.done)
    [ -n "$n" ] && [ "$n" -ge 4 ]
}
check "four tiles finish" wait_until 60 four_done
total=$(api GET "/v1/jobs/$id" | jget tiles.total)
kill -KILL "$XSD_PID"
wait "$XSD_PID" 2>/dev/null
XSD_PID=
tdir="$STATE/jobs/$id/tiles"
mapfile -t done_tiles < <(cd "$tdir" && ls tile-*.exr | sed 's/tile-0*\([0-9][0-9]*\)\.exr/\1/; s/^$/0/' | sort -n)
check "four to $((total - 1)) of $total tile files on disk (${#done_tiles[@]})" \
    test "${#done_tiles[@]}" -ge 4 -a "${#done_tiles[@]}" -lt "$total"
tfile() { printf '%s/tile-%04d.exr' "$tdir" "$1"; }
a=${done_tiles[0]} b=${done_tiles[1]} c=${done_tiles[2]}
# 1. A header attribute's value: the file is still a valid EXR.
python3 - "$(tfile "$a")" <<'PY'
import sys
p = sys.argv[1]
b = bytearray(open(p, "rb").read())
i = b.index(b"pixelAspectRatio\0float\0") + len("pixelAspectRatio\0float\0") + 4
b[i] ^= 0x01
open(p, "wb").write(b)
PY
check "the header-damaged tile still reads as an EXR" "$EXRTOOL" stat "$(tfile "$a")"
# 2. Bytes in the middle.
python3 - "$(tfile "$b")" <<'PY'
import sys
p = sys.argv[1]
b = bytearray(open(p, "rb").read())
m = len(b) // 2
for i in range(m, m + 8):
    b[i] ^= 0x5A
open(p, "wb").write(b)
PY
# 3. Cut in half.
f=$(tfile "$c")
head -c $(($(stat -c %s "$f") / 2)) "$f" >"$TMP/cut" && cp "$TMP/cut" "$f"
count fault tile_header_flipped 1
count fault tile_bytes_flipped 1
count fault tile_truncated 1

start_xsd --workers 2 --lag-ms 0
wait_state "$id" done 120
fetch_result "$id" "$TMP/got.exr"
same_bits "$TMP/ref.exr" "$TMP/got.exr" "job resumed with three damaged tiles"
for t in "$a" "$b" "$c"; do
    n=$(api GET "/v1/jobs/$id/log?tile=$t" | grep -c "^== tile $t (attempt")
    check "damaged tile $t was rendered again (headers: $n)" test "$n" = 2
done
check "the daemon says why the header-damaged tile is unsound" \
    grep -q "tile-$(printf %04d "$a").exr: the file does not match its checksum" "$XSD_LOG"
for t in "${done_tiles[@]:3}"; do
    n=$(api GET "/v1/jobs/$id/log?tile=$t" | grep -c "^== tile $t (attempt")
    check "untouched tile $t was kept (headers: $n)" test "$n" = 1
done
stop_xsd
finish
