#!/usr/bin/env bash
# `make upgrade`: move uv.lock to the newest versions pyproject.toml allows, tested before it lands.
#
# The working tree is copied to a scratch folder; there the lock is re-resolved (`uv lock
# --upgrade`), and `make test` installs it into a fresh environment and runs the suite on it.
# Only a green run copies the new uv.lock back and prints the versions that moved: what is left
# is one diff of uv.lock to review and commit. A red run leaves uv.lock untouched
# and keeps the scratch folder, with its test log, for a look.
set -euo pipefail
cd "$(dirname "$0")/.."
UV=$(realpath "${UV:?the uv to use, e.g. .uv/bin/uv}")
PYTHON=${PYTHON:-python3}
scratch=$(mktemp -d -t tidemark-upgrade.XXXXXX)
git ls-files --cached --others --exclude-standard -z | tar --null -cf - -T - | tar -xf - -C "$scratch"
echo "upgrade: re-resolving the lock in $scratch"
(cd "$scratch" && "$UV" lock --upgrade --python "$PYTHON" 2>&1 | tee lock.log)
if cmp -s uv.lock "$scratch/uv.lock"; then
    echo "upgrade: every locked version is already the newest allowed; nothing to do"
    rm -rf "$scratch"
    exit 0
fi
echo "upgrade: testing the new lock (log: $scratch/test.log)"
if (cd "$scratch" && make test PYTHON="$PYTHON") >"$scratch/test.log" 2>&1; then
    tail -n 3 "$scratch/test.log"
    cp "$scratch/uv.lock" uv.lock
    echo "upgrade: tests green; uv.lock updated. What moved:"
    grep -E '^(Updated|Added|Removed) ' "$scratch/lock.log" || true
    rm -rf "$scratch"
    echo "upgrade: review 'git diff uv.lock', run 'make test', commit the lock on its own"
else
    tail -n 30 "$scratch/test.log"
    echo "upgrade: the tests failed on the new versions; uv.lock is unchanged." >&2
    echo "upgrade: the scratch copy is kept for a look: $scratch" >&2
    exit 1
fi
