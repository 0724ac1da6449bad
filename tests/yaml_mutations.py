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
