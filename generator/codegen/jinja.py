"""The one Jinja2 environment of the package: the templates of templates/, rendered strictly
(an unknown name is an error), with the whitespace rules every template is written for."""
from __future__ import annotations

import jinja2

from attitude_nmpc.resources import templates_dir


def environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(templates_dir())), undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True, autoescape=False)
