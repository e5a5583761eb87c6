"""Names of a scene's bodies, obstacles and contacts: what the CSV columns and plots are called.

A name given with ``name=`` is kept as it is; a body without one is
``"body i"`` (its index in the scene), an obstacle ``"plane"``, ``"disk"`` or
``"surface"``, and a contact ``"A-B"`` from the names of its two sides. Two
things given the same name are refused: a column or a plot legend must say
which one it is. An automatic name that is already taken gets a number,
``"body 0-plane (2)"``.
"""

_KIND = {"RigidPlane": "plane", "RigidDisk": "disk"}


def _given(name, arg):
    """A user's ``name=``: None or a string that can head a CSV column."""
    if name is None:
        return None
    if not isinstance(name, str) or not name.strip() or any(ch in name for ch in ",\n\r\""):
        raise ValueError(f"{arg}.name must be a non-empty string without commas, quotes or "
                         f"line breaks (it heads CSV columns), got {name!r}")
    return name


def _unique(candidate, taken):
    name, k = candidate, 2
    while name in taken:
        name, k = f"{candidate} ({k})", k + 1
    return name


def scene_names(bodies, contacts):
    """``(body_names, contact_names)``, one unique string each.

    Parameters
    ----------
    bodies : list of ElasticBody
    contacts : list of Contact

    Raises
    ------
    ValueError
        Naming the argument (``bodies[i].name``, ``contacts[k].name`` or
        ``contacts[k].b.name``) when a name is not a string or is given twice.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> a, b, wall = NS(name="A"), NS(name=None), NS(name=None)
    >>> scene_names([a, b], [NS(a=a, b=b, name=None, elastic_target=True),
    ...                      NS(a=b, b=a, name=None, elastic_target=True),
    ...                      NS(a=a, b=wall, name=None, elastic_target=False)])
    (['A', 'body 1'], ['A-body 1', 'body 1-A', 'A-surface'])
    """
    things = [(f"bodies[{i}]", b) for i, b in enumerate(bodies)]
    seen = {id(b) for b in bodies}
    for k, c in enumerate(contacts):
        if not c.elastic_target and id(c.b) not in seen:
            seen.add(id(c.b))
            things.append((f"contacts[{k}].b", c.b))
    owner = {}                         # a given name -> the argument that gave it
    given = [(arg, _given(getattr(c, "name", None), arg)) for arg, c in things]
    given += [(f"contacts[{k}]", _given(c.name, f"contacts[{k}]")) for k, c in enumerate(contacts)]
    for arg, name in given:
        if name is None:
            continue
        if name in owner:
            raise ValueError(f"{arg}.name: {name!r} is already the name of {owner[name]}; "
                             "names must be unique within a scene")
        owner[name] = arg
    taken = set(owner)
    names = {}
    for i, (arg, thing) in enumerate(things):
        name = getattr(thing, "name", None)
        if name is None:
            auto = f"body {i}" if arg.startswith("bodies") else _KIND.get(type(thing).__name__, "surface")
            name = _unique(auto, taken)
            taken.add(name)
        names[id(thing)] = name
    contact_names = []
    for c in contacts:
        name = c.name
        if name is None:
            name = _unique(f"{names[id(c.a)]}-{names[id(c.b)]}", taken)
            taken.add(name)
        contact_names.append(name)
    return [names[id(b)] for b in bodies], contact_names
