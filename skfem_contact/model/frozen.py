"""Objects a run reads at every step: immutable once a run (or construction) is over.

A run caches what it assembles from a body or an obstacle; an attribute set
afterwards would be ignored, or half applied (a plane whose velocity changed
mid-run jumped to ``point + v t``). :class:`Frozen` refuses it with an
``AttributeError`` that says why and what to do instead.
"""


class Frozen:
    """Refuses attribute changes once ``_frozen`` is set (by :meth:`_freeze`)."""

    #: set on the instance by :meth:`_freeze`
    _frozen = False

    def _frozen_message(self, name):
        """Why ``name`` cannot change now, and what to do instead (subclasses say)."""
        return f"{type(self).__name__} is immutable: {name} cannot change"

    def __setattr__(self, name, value):
        if self._frozen:
            raise AttributeError(self._frozen_message(name))
        object.__setattr__(self, name, value)

    def _freeze(self):
        object.__setattr__(self, "_frozen", True)
