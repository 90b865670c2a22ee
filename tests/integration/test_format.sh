#!/usr/bin/env bash
# The C sources are formatted as .clang-format says (issue 15's format check): clang-format
# --dry-run -Werror over every .c and .h under proto/, worker/, daemon/, client/ and tests/.
# Fails naming each file that is not (fix: clang-format -i FILE), and fails if clang-format is
# missing (deploy/install-deps.sh installs it) or finds no file at all.
set -uo pipefail
SRC=${XS_SOURCE_ROOT:?XS_SOURCE_ROOT must name the source tree}
if ! command -v clang-format >/dev/null; then
    echo "FAIL: clang-format is not installed (deploy/install-deps.sh installs it)"
    exit 1
fi
cd "$SRC" || exit 1
checked=0
bad=()
while IFS= read -r -d '' f; do
    checked=$((checked + 1))
    clang-format --style=file --dry-run -Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done < <(find proto worker daemon client tests -name '*.[ch]' -print0 | sort -z)
if [ "$checked" -eq 0 ]; then
    echo "FAIL: no C file found under $SRC"
    exit 1
fi
if [ ${#bad[@]} -gt 0 ]; then
    echo "FAIL: ${#bad[@]} of $checked files differ from .clang-format (clang-format -i FILE):"
    printf '  %s\n' "${bad[@]}"
    exit 1
fi
echo "$checked files formatted as .clang-format says"
