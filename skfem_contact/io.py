"""Saving and loading results (to be completed)."""


def save(result, path):
    raise NotImplementedError("skfem_contact.io.save is not written yet")
