"""See what the model sees: `lola-data view` (Rerun recordings of episodes and of the training
stream) and `mix --html` (a self-contained browser report). Rerun is the optional extra `[view]`;
the HTML report needs nothing beyond the core install."""

from __future__ import annotations

from types import ModuleType

from lola_data.errors import LolaDataError

INSTALL_HINT = "pip install 'lola-data[view]'"


def require_rerun() -> ModuleType:
    """The `rerun` module, or the one-line error that says how to get it."""
    try:
        import rerun
    except ImportError as exc:
        raise LolaDataError(f"`lola-data view` needs the Rerun SDK, which is not installed ({exc}); "
                            f"install it with: {INSTALL_HINT}") from None
    return rerun
