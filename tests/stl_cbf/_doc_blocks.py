"""The one python code block between ``<!-- BEGIN name -->`` and ``<!-- END name -->`` of a page."""

from __future__ import annotations

import re
from pathlib import Path


def python_block(page: Path, name: str) -> str:
    """The code of the single python block inside the page's ``name`` markers."""
    text = page.read_text(encoding="utf-8")
    block = re.search(rf"<!-- BEGIN {name} -->(.*?)<!-- END {name} -->", text, re.S)
    assert block, f"{page.name} has no {name} block"
    code = re.findall(r"```python\n(.*?)```", block.group(1), re.S)
    assert len(code) == 1, f"the {name} block must hold exactly one python code block"
    return code[0]
