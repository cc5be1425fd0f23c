"""Checkpoint kinds: the name a saved module is rebuilt by. Classes register themselves, so the
checkpoint code needs no import of the packages that define them (no import cycles)."""
import importlib

_KINDS: dict = {}
# the modules whose import registers the built-in kinds
_PROVIDERS = ("corde_rl.policies.diffusion", "corde_rl.policies.corde", "corde_rl.policies.vdd",
              "corde_rl.concepts.autocgp", "corde_rl.concepts.himacon", "corde_rl.concepts.reference")


def register_kind(name: str):
    """Decorator: ``builder(**hparams)`` (a class or a function) is how kind ``name`` is rebuilt."""
    def add(builder_fn):
        _KINDS[name] = builder_fn
        return builder_fn
    return add


def _load_builtin() -> None:
    for module in _PROVIDERS:
        importlib.import_module(module)


def kinds() -> dict:
    _load_builtin()
    return dict(_KINDS)


def builder(kind: str):
    known = kinds()
    if kind not in known:
        raise ValueError(f"no checkpoint kind '{kind}'; known: {sorted(known)}")
    return known[kind]


def kind_of(module) -> str:
    for kind, cls in kinds().items():
        if isinstance(cls, type) and type(module) is cls:
            return kind
    raise ValueError(f"no checkpoint kind for {type(module).__name__}; known: {sorted(kinds())}")
