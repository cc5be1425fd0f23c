"""Run by ``corde_rl.utils.adoption`` inside another checkout of the project (its root first on ``sys.path``):
prints, as JSON, per artefact kind (and, for demos, per task), the code identity that checkout's own hasher
gives its code ("built": what its manifests record) and the one the hasher file named on the command line gives
it ("now": comparable with this checkout's keys). Standalone: it imports only the other checkout's package."""
import importlib.util
import json
import sys
import types


def load_hasher(path: str):
    spec = importlib.util.spec_from_file_location("corde_adoption_hasher", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(hasher_path: str, root: str, neutral: list[str], tasks: list[str]) -> dict:
    import corde_rl
    from corde_rl import builders
    from corde_rl.tasks import registry

    if not corde_rl.__file__.startswith(root):
        raise SystemExit(f"identities_at_checkout: imported corde_rl from {corde_rl.__file__}, not under {root}")
    hasher = load_hasher(hasher_path)
    task_modules = {}
    for name in tasks:
        module = registry.task_module(name)
        if module is not None:
            importlib.import_module(module)
            task_modules[name] = registry.task_module(name)  # the registered class's own module
    out = {}
    for kind, sources in builders.KIND_SOURCES.items():
        for task, module in (task_modules.items() if kind == "demos" else [(None, None)]):
            fake = types.SimpleNamespace(task=types.new_class("Task", exec_body=lambda ns: ns.update(
                __module__=module))() if module else None)
            roots = sources + ((module,) if module else ())
            out[f"{kind}:{task}" if task else kind] = {
                "built": builders.Builder.code(fake, kind),
                "now": hasher.code_identity(roots, shallow=(("corde_rl.builders", "Builder",
                                                             builders.KIND_BUILDERS[kind], tuple(neutral)),))}
    return out


if __name__ == "__main__":
    hasher_path, root, neutral, tasks = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), json.loads(sys.argv[4])
    print(json.dumps(main(hasher_path, root, neutral, tasks)))
