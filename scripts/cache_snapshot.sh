#!/usr/bin/env bash
# Carries the artefact store (cache/: finished artefacts and training checkpoints) across machines that keep
# only the branch that was submitted. `save` writes cache/ as a root commit ("artefact store snapshot ...") and
# joins it to BRANCH as the second parent of a commit whose tree is BRANCH's own: the branch's files, index and
# working tree stay as they were, and every clone of the branch brings the snapshot along. Locks and half-built
# directories are left out. `restore` unpacks the newest snapshot reachable from BRANCH into cache/.
#   bash scripts/cache_snapshot.sh save [BRANCH]      bash scripts/cache_snapshot.sh restore [BRANCH]
# BRANCH defaults to the checked-out branch. Each snapshot stays in the history: save after long stages, not often,
# and leave out what is cheap to rebuild: SNAPSHOT_SKIP="demos" skips those kinds (cache/demos: a suite's scripted
# demonstrations rebuild bit-identically in about 20 minutes). Checkpoints' previous copies (*.prev.pt) are skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
op=${1:?usage: cache_snapshot.sh save|restore [BRANCH]} cache=${CACHE_DIR:-cache}
branch=${2:-$(git symbolic-ref --short -q HEAD || true)}
[ -n "$branch" ] || { echo "HEAD is detached: name the branch" >&2; exit 2; }
git rev-parse --verify -q "refs/heads/$branch" >/dev/null || { echo "no branch $branch" >&2; exit 1; }
marker="artefact store snapshot"
case "$op" in
  save)
    [ -d "$cache" ] || { echo "no artefact store at $cache" >&2; exit 1; }
    git config user.name >/dev/null || export GIT_AUTHOR_NAME=corde_rl GIT_COMMITTER_NAME=corde_rl \
      GIT_AUTHOR_EMAIL=corde_rl@localhost GIT_COMMITTER_EMAIL=corde_rl@localhost  # a machine without an identity
    index=$(mktemp -u)
    skip=(); for kind in ${SNAPSHOT_SKIP:-}; do skip+=(":!$kind/**"); done
    GIT_INDEX_FILE=$index git --work-tree="$cache" add -A --force -- . ':!*.lock' ':!*.tmp-*' ':!*.old-*' \
      ':!*.prev.pt' "${skip[@]}"
    tree=$(GIT_INDEX_FILE=$index git write-tree)
    rm -f "$index"
    snapshot=$(echo "$marker $(date -u +%FT%TZ)" | git commit-tree "$tree")
    tip=$(git rev-parse "refs/heads/$branch")
    joined=$(echo "keep the $marker ${snapshot:0:12} in $branch's history (tree unchanged)" |
      git commit-tree "$tip^{tree}" -p "$tip" -p "$snapshot")
    git update-ref "refs/heads/$branch" "$joined" "$tip"
    echo "saved $cache as $snapshot, joined to $branch ($joined; $(git cat-file -s "$tree") tree bytes, files" \
      "$(git ls-tree -r "$tree" | wc -l))";;
  restore)
    snapshot=$(git rev-list -1 --grep="^$marker" "refs/heads/$branch")
    [ -n "$snapshot" ] || { echo "no $marker in the history of $branch" >&2; exit 1; }
    mkdir -p "$cache"
    git archive "$snapshot" | tar -x -C "$cache"
    echo "restored $snapshot ($(git log -1 --format=%s "$snapshot")) into $cache" \
      "(finished artefacts are verified by their checksums on reuse)";;
  *) echo "usage: cache_snapshot.sh save|restore [BRANCH]" >&2; exit 2;;
esac
