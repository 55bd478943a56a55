"""Reading YAML data (scenario and scene files) that may come from anyone.

PyYAML's safe loader is safe against code, not against size: a few hundred
bytes of nested aliases ("billion laughs") expand to gigabytes once anything
walks the result, and its pure-Python parser took over a minute on a 14 MB
list. So: the C parser where PyYAML has it, a size limit on the text, a
budget on the values the data expands to (aliases counted each time they are
used), and duplicate keys refused (PyYAML keeps the last one silently).
"""

from __future__ import annotations

import yaml

from binpick.errors import ScenarioError

_BaseLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

# bytes: far beyond any scenario or scene file the project writes or ships.
MAX_TEXT = 8 << 20
# Values (mappings, lists and scalars) a file may expand to, aliases counted at each use.
MAX_VALUES = 1_000_000


class DataLoader(_BaseLoader):
    """The safe loader (C parser where available), refusing duplicate keys."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:  # an unhashable key: the base constructor says so
                break
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}"[:80], key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


DataLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                           DataLoader.construct_mapping)


def load_yaml(text: str, what: str, loader: type = DataLoader):
    """The data in YAML ``text``; ScenarioError naming ``what`` if it is too big, malformed,
    has a duplicate key, or expands (through aliases) beyond MAX_VALUES values."""
    if len(text) > MAX_TEXT:
        raise ScenarioError(f"{what} is {len(text) / 2**20:.1f} MB; expected at most "
                            f"{MAX_TEXT >> 20} MB of YAML")
    try:
        data = yaml.load(text, Loader=loader)
    except yaml.YAMLError as e:
        raise ScenarioError(f"{what}: malformed YAML: {str(e)[:500]}") from None
    check_expansion(data, what)
    return data


def check_expansion(data, what: str, budget: int = MAX_VALUES) -> None:
    """Count the values ``data`` holds, shared ones each time they appear, and stop at
    ``budget``: the walk itself is bounded."""
    stack, count = [data], 0
    while stack:
        value = stack.pop()
        count += 1
        if count > budget:
            raise ScenarioError(f"{what} expands to more than {budget} values (nested YAML "
                                f"aliases?); expected plain data")
        if isinstance(value, dict):
            stack.extend(value.keys())
            stack.extend(value.values())
        elif isinstance(value, list | tuple):
            stack.extend(value)
