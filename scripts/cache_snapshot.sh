#!/usr/bin/env bash
# Carries the artefact store (cache/: finished artefacts and training checkpoints) across machines that keep
# only the branch that was submitted. `save` writes cache/ as a commit ("artefact store snapshot ...") and joins it
# to BRANCH as the second parent of a commit whose tree is BRANCH's own: the branch's files, index and working tree
# stay as they were, and every clone of the branch brings the snapshot along. A snapshot is the child of the newest
# one before it and holds the union of that one's files and cache/'s (cache/'s copy wins), so a commit's diff is only
# what changed since: a session's submission carries the new artefacts, not the whole store again (a submission's
# diffs are capped at 256 MiB; `save` refuses, changing nothing, when one snapshot would add more than
# SNAPSHOT_MAX_MB, default 200). SNAPSHOT_FRESH=1 starts a root snapshot of cache/ alone (drops what cache/ lacks).
# Locks and half-built directories are left out. `restore` unpacks the newest snapshot reachable from BRANCH.
#   bash scripts/cache_snapshot.sh save [BRANCH]      bash scripts/cache_snapshot.sh restore [BRANCH]
# BRANCH defaults to the checked-out branch. Save after long stages, not often, and leave out what is cheap to
# rebuild: SNAPSHOT_SKIP="demos" skips those kinds (cache/demos: a suite's scripted demonstrations rebuild
# bit-identically in about 20 minutes). Checkpoints' previous copies (*.prev.pt) are skipped.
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
    previous=""
    [ "${SNAPSHOT_FRESH:-0}" = 1 ] || previous=$(git rev-list -1 --grep="^$marker" "refs/heads/$branch")
    index=$(mktemp -u)
    trap 'rm -f "$index"' EXIT
    if [ -n "$previous" ]; then GIT_INDEX_FILE=$index git read-tree "$previous^{tree}"; fi
    skip=(); for kind in ${SNAPSHOT_SKIP:-}; do skip+=(":!$kind/**"); done
    GIT_INDEX_FILE=$index git --work-tree="$cache" add --no-all --force -- . ':!*.lock' ':!*.tmp-*' ':!*.old-*' \
      ':!*.prev.pt' "${skip[@]}"
    tree=$(GIT_INDEX_FILE=$index git write-tree)
    base=$(git hash-object -w -t tree /dev/null)  # the empty tree, for a first snapshot
    if [ -n "$previous" ]; then base=$(git rev-parse "$previous^{tree}"); fi
    added=$(git diff-tree -r --no-renames --diff-filter=AM "$base" "$tree" |
      awk '{print $4}' | git cat-file --batch-check='%(objectsize)' | awk '{s += $1} END {print s + 0}')
    added_mb=$(( (added + 1048575) / 1048576 )) max_mb=${SNAPSHOT_MAX_MB:-200}
    if [ "$added_mb" -gt "$max_mb" ]; then
      echo "refused: this snapshot would add $added_mb MiB to the history (SNAPSHOT_MAX_MB=$max_mb); nothing" \
        "was saved. Skip kinds that rebuild cheaply (SNAPSHOT_SKIP=\"demos\") or raise the limit" >&2
      exit 3
    fi
    snapshot=$(echo "$marker $(date -u +%FT%TZ)" | git commit-tree "$tree" ${previous:+-p "$previous"})
    tip=$(git rev-parse "refs/heads/$branch")
    joined=$(echo "keep the $marker ${snapshot:0:12} in $branch's history (tree unchanged)" |
      git commit-tree "$tip^{tree}" -p "$tip" -p "$snapshot")
    git update-ref "refs/heads/$branch" "$joined" "$tip"
    echo "saved $cache as $snapshot (${previous:+child of ${previous:0:12}, }adds $added_mb MiB; files" \
      "$(git ls-tree -r "$tree" | wc -l)), joined to $branch ($joined)";;
  restore)
    snapshot=$(git rev-list -1 --grep="^$marker" "refs/heads/$branch")
    [ -n "$snapshot" ] || { echo "no $marker in the history of $branch" >&2; exit 1; }
    mkdir -p "$cache"
    git archive "$snapshot" | tar -x -C "$cache"
    echo "restored $snapshot ($(git log -1 --format=%s "$snapshot")) into $cache" \
      "(finished artefacts are verified by their checksums on reuse)";;
  *) echo "usage: cache_snapshot.sh save|restore [BRANCH]" >&2; exit 2;;
esac
