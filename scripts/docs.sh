#!/usr/bin/env bash
# The docs gate (make docs): build the site strictly, so that any warning fails it: a broken
# link, a missing reference, a docstring mkdocstrings cannot render. `--quiet` is not used: with
# it, mkdocs 1.6 stops counting warnings and a strict build passes on them.
#   scripts/docs.sh [CONFIG [SITE_DIR]]   (default mkdocs.yml, the config's site_dir)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
config=${1:-$root/mkdocs.yml}
args=(build --strict --config-file "$config")
[[ -n "${2:-}" ]] && args+=(--site-dir "$2")
log=$(mktemp)
trap 'rm -f "$log"' EXIT
# the build's INFO lines are noise in `make test`; its warnings and errors are printed whatever happens
if ! NO_MKDOCS_2_WARNING=1 "$root/.venv/bin/mkdocs" "${args[@]}" >"$log" 2>&1; then
  grep -v '^INFO ' "$log" >&2 || true
  echo "docs: the strict build failed (above)" >&2
  exit 1
fi
if grep -q '^WARNING\|^ERROR' "$log"; then  # belt and braces: a warning strict mode did not count
  grep '^WARNING\|^ERROR' "$log" >&2
  echo "docs: the build warned (above)" >&2
  exit 1
fi
site=$(grep -o 'Building documentation to directory: .*' "$log" | sed 's/.*: //')
echo "docs: built $site/index.html"
