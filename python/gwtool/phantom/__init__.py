"""Vessel phantoms: image import (segmentation, centreline graph), zones, targets, subgoals, terminals.

See docs/contracts.md, section gwtool.phantom, for the API the environment builds against.
"""

from gwtool.phantom.bundled import list_bundled
from gwtool.phantom.phantom import Phantom
from gwtool.phantom.targets import Target

__all__ = ["Phantom", "Target", "list_bundled", "import_image"]


def import_image(*args, **kwargs):
    """See gwtool.phantom.importer.import_image (imported on first use: the image pipeline's scikit-image,
    scipy.stats, skan and matplotlib take seconds to import, and loading a phantom needs none of them)."""
    from gwtool.phantom.importer import import_image as _imp

    return _imp(*args, **kwargs)
