"""Files the artefacts earlier commits built under this checkout's keys, where this checkout's code for their kind
is the same (``corde_rl.utils.adoption``): a teacher trained for hours before an unrelated change, or before the
keying changed, is reused unflagged instead of retrained.

    python scripts/adopt_artefacts.py c6dc647 [more commits] [--cache cache] [--dry-run]
"""
import argparse

from corde_rl.utils.adoption import adopt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("commits", nargs="+", help="commits whose artefacts to adopt")
    parser.add_argument("--cache", default="cache", help="the artefact store (run.cache_dir)")
    parser.add_argument("--dry-run", action="store_true", help="only say what would be adopted")
    args = parser.parse_args()
    for commit in args.commits:
        found = adopt(args.cache, commit, dry_run=args.dry_run)
        print(f"{commit}: {len(found)} entries built by it")
        for a in found:
            print(f"  {a.kind:14s} {a.source.name} -> {a.target or '-':12s} {a.status}")


if __name__ == "__main__":
    main()
