"""YAML as the framework reads it: PyYAML's safe loader with YAML 1.2 booleans.

YAML 1.1 (PyYAML's default) reads bare ``on``, ``off``, ``yes``, ``no``, ``y``, ``n`` as
booleans, which would turn a scene's ``on:`` key or a state's ``on:`` map into ``True``;
here only ``true``/``false`` are booleans. Task files add their own bounds on top
(:mod:`orchestrator.schema.yaml_reader`).
"""

from __future__ import annotations

import re

import yaml


class Yaml12Loader(yaml.SafeLoader):
    """Safe constructors only, YAML 1.2 booleans."""


Yaml12Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)
