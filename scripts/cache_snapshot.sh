#!/usr/bin/env bash
# Carries the artefact store (cache/, finished artefacts and training checkpoints) across machines that keep
# only the git repository: `save` writes it as one orphan commit on BRANCH (the working tree and index are left
# alone; locks and half-built directories are skipped), `restore` unpacks that commit into cache/.
#   bash scripts/cache_snapshot.sh save [BRANCH]      bash scripts/cache_snapshot.sh restore [BRANCH]
set -euo pipefail
cd "$(dirname "$0")/.."
op=${1:?usage: cache_snapshot.sh save|restore [BRANCH]} branch=${2:-cache-store} cache=${CACHE_DIR:-cache}
case "$op" in
  save)
    [ -d "$cache" ] || { echo "no artefact store at $cache" >&2; exit 1; }
    index=$(mktemp -u)
    GIT_INDEX_FILE=$index git --work-tree="$cache" add -A --force -- . ':!*.lock' ':!*.tmp-*' ':!*.old-*'
    tree=$(GIT_INDEX_FILE=$index git write-tree)
    rm -f "$index"
    git config user.name >/dev/null || export GIT_AUTHOR_NAME=corde_rl GIT_COMMITTER_NAME=corde_rl \
      GIT_AUTHOR_EMAIL=corde_rl@localhost GIT_COMMITTER_EMAIL=corde_rl@localhost  # a machine without an identity
    commit=$(echo "artefact store snapshot $(date -u +%FT%TZ)" | git commit-tree "$tree")
    git update-ref "refs/heads/$branch" "$commit"
    echo "saved $cache to branch $branch ($commit)";;
  restore)
    git rev-parse --verify -q "refs/heads/$branch" >/dev/null || { echo "no branch $branch" >&2; exit 1; }
    mkdir -p "$cache"
    git archive "refs/heads/$branch" | tar -x -C "$cache"
    echo "restored branch $branch into $cache (finished artefacts are verified by their checksums on reuse)";;
  *) echo "usage: cache_snapshot.sh save|restore [BRANCH]" >&2; exit 2;;
esac
