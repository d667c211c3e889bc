#!/usr/bin/env bash
# Checks the tracked C and C++ files against .clang-format with clang-format-14 (ctest clang_format).
# .clang-format describes the code as it is; the files it would still change when it was added are
# listed in tools/clang_format_pending.txt and skipped: take a file off the list when it is
# reformatted (`clang-format-14 -i FILE`). Every new file is checked.
#   tools/check_format.sh [clang-format binary]
set -euo pipefail
cd "$(dirname "$0")/.."
cf="${1:-clang-format-14}"
pending="tools/clang_format_pending.txt"
mapfile -t files < <(git ls-files '*.hpp' '*.cpp' '*.h' '*.c' | grep -v '^single_include/' | grep -vxF -f <(grep -v '^#' "$pending"))
"$cf" --dry-run -Werror "${files[@]}"
echo "clang-format: ${#files[@]} files match .clang-format ($(grep -vc '^#' "$pending") pending in $pending)"
