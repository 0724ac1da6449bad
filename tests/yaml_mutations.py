"""Mutating YAML documents for the fuzz tests (robot files and cycle files share this)."""

from __future__ import annotations

import copy

from hypothesis import strategies as st

ACTIONS = ("drop", "retype", "perturb", "duplicate", "rename", "extend", "shorten")


def paths(node, prefix=()):
    """Every key path of a nested YAML document."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from paths(v, prefix + (i,))


def get_parent(doc, path):
    node = doc
    for key in path[:-1]:
        node = node[key]
    return node


def mutate(draw, doc, nasty_values, factors, extensions, rounds=(1, 3)) -> None:
    """Apply 1–3 random mutations to ``doc`` in place: drop, retype to a nasty value, scale a
    number, duplicate a list item, rename a key, extend or shorten a list."""
    for _ in range(draw(st.integers(*rounds))):
        all_paths = [p for p in paths(doc) if p]
        if not all_paths:
            return
        path = draw(st.sampled_from(all_paths))
        parent = get_parent(doc, path)
        key = path[-1]
        action = draw(st.sampled_from(ACTIONS))
        try:
            value = parent[key]
        except (KeyError, IndexError, TypeError):
            continue
        if action == "drop":
            del parent[key]
        elif action == "retype":
            parent[key] = copy.deepcopy(draw(st.sampled_from(nasty_values)))
        elif action == "perturb" and isinstance(value, int | float) and not isinstance(value, bool):
            parent[key] = value * draw(st.sampled_from(factors))
        elif action == "duplicate" and isinstance(parent, list):
            parent.append(copy.deepcopy(value))
        elif action == "rename" and isinstance(parent, dict):
            parent[str(key) + "_x"] = parent.pop(key)
        elif action == "extend" and isinstance(value, list):
            value.append(draw(st.sampled_from(extensions)))
        elif action == "shorten" and isinstance(value, list) and value:
            value.pop()


#: What :func:`mutate_structure` does: each makes a file every loader must refuse.
STRUCTURAL_ACTIONS = ("unknown_key", "rename", "retype", "bad_choice")
#: Keys whose string value is a choice among names (a kind, a profile).
CHOICE_KEYS = ("kind", "profile")


def _other_type(value):
    """A value of another JSON type than ``value`` (of the types the shipped files use)."""
    if value is None or isinstance(value, int | float) and not isinstance(value, bool):
        return "text"
    if isinstance(value, str):
        return 1.5
    if isinstance(value, list):
        return {"zz": 1}
    return [1.5]


def mutate_structure(draw, doc) -> str:
    """One structural mutation of ``doc`` in place — a key no mapping allows, a key renamed, a
    value of another type, a choice that is none — where every mapping of the document is closed
    and every value has one type; returns what was done (``"action path"``)."""
    action = draw(st.sampled_from(STRUCTURAL_ACTIONS))
    every = [p for p in paths(doc) if p]
    if action == "unknown_key":
        mappings = [p for p in paths(doc) if isinstance(_at(doc, p), dict)]
        path = draw(st.sampled_from(mappings))
        _at(doc, path)["zz_unknown"] = 1
    elif action == "rename":
        path = draw(st.sampled_from([p for p in every if isinstance(p[-1], str)]))
        parent = get_parent(doc, path)
        parent[path[-1] + "_x"] = parent.pop(path[-1])
    elif action == "retype":
        path = draw(st.sampled_from(every))
        parent = get_parent(doc, path)
        parent[path[-1]] = _other_type(parent[path[-1]])
    else:
        choices = [p for p in every if p[-1] in CHOICE_KEYS]
        if not choices:  # no choice in this document: a key no mapping allows at the top
            doc["zz_unknown"] = 1
            return "unknown_key ()"
        path = draw(st.sampled_from(choices))
        get_parent(doc, path)[path[-1]] = "zz_not_a_choice"
    return f"{action} {path}"


def _at(doc, path):
    node = doc
    for key in path:
        node = node[key]
    return node
