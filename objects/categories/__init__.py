"""Definitions of the 31 VMRD categories; importing this package registers them."""

from objects.categories import household, paper_objects  # noqa: F401
