"""The FMUs: each model's own folder, the FMI glue they share, and their build.

* ``plant/``, ``reference/``, ``controller/<name>/``: each model's declaration, C file and,
  where it has one, its symbolic model or derivation and the C generated from it;
* ``native/fmi2.c`` (native FMUs) and ``python/`` (pythonfmu FMUs): the FMI glue over the
  core's component layer (``hydroservo/csrc``);
* :mod:`.model_description`, :mod:`.build`: the modelDescription and the builds of the four sets;
* :mod:`.generate`: ``python -m fmus.generate`` writes every model's generated C.
"""


def specs() -> list:
    """Every model, in the order of the core library: the Plant, the Reference and every registered controller.

    Returns
    -------
    list of hydroservo.spec.ModelSpec
    """
    from .controller import CONTROLLERS
    from .plant import PLANT
    from .reference import REFERENCE
    return [PLANT, REFERENCE] + [c.spec for c in CONTROLLERS.values()]


def spec(name: str):
    """The model called ``name`` (``Plant``, ``Reference``, ``PI``, ...).

    Returns
    -------
    hydroservo.spec.ModelSpec
    """
    for s in specs():
        if s.name == name:
            return s
    raise KeyError(f"no model named {name!r} (models: {', '.join(s.name for s in specs())})")
