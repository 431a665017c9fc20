"""How a benchmark hands its result over: JSON on stdout, and the same in a file on request."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def emit(result: dict[str, Any], path: Path | None = None, indent: int = 2) -> None:
    """Print ``result`` as JSON and, when ``path`` is given, write it there too (its folder
    made)."""
    text = json.dumps(result, indent=indent)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + "\n")
    print(text)
